"""`chatsearch study` in a real headless browser: Debian's chromium through its chromedriver
(selenium, no driver download), a `study serve` subprocess, ten questions answered by clicking,
then `study export` and the CSV checked. Chromium, the driver and selenium come from `make install`."""

from __future__ import annotations

import json
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from chatsearch.lab.data import CSV_COLUMNS, load_crowd_csv
from chatsearch.lab.study import Study

pytestmark = pytest.mark.slow

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
REGIONS = ["helsinki-bulevardi", "helsinki-aleksanterinkatu"]
RELATIONS = ["near", "behind", "in front of", "across from"]
ARGS = ["--regions", ",".join(REGIONS), "--relations", ",".join(RELATIONS), "--per-worker", "10", "--seed", "3"]


def chrome():
    """Headless chromium driven through /usr/bin/chromedriver; fails (never skips) without them."""
    missing = [p for p in (CHROMIUM, DRIVER) if not Path(p).is_file()]
    if missing:
        pytest.fail(f"{' and '.join(missing)} missing: run `make install` (it installs Debian's chromium and "
                    "chromium-driver)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail("selenium is not installed: run `make install` (the test extra)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=760,1000",
              "--no-first-run", "--disable-extensions", "--disable-background-networking"):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def start_server(answers: Path) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "chatsearch", "study", "serve", *ARGS, "--port", "0",
                             "--answers", str(answers)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if select.select([proc.stdout], [], [], 0.5)[0]:
            line = proc.stdout.readline()
            if "http://127.0.0.1:" in line:
                return proc, line.split("study on ", 1)[1].split(" ", 1)[0].rstrip("/")
        if proc.poll() is not None:
            break
    proc.kill()
    pytest.fail(f"`chatsearch study serve` did not start: {proc.stderr.read()}")


def test_ten_questions_in_the_browser_then_export(tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as ec
    from selenium.webdriver.support.ui import WebDriverWait

    answers, out = tmp_path / "study.jsonl", tmp_path / "crowd.csv"
    mirror = Study(REGIONS, RELATIONS, tmp_path / "never-written.jsonl", per_worker=10, seed=3)  # the server's items
    driver = chrome()
    proc, base = start_server(answers)
    clicked: list[tuple] = []
    try:
        wait = WebDriverWait(driver, 30)
        driver.get(base + "/")
        wait.until(ec.visibility_of_element_located((By.ID, "worker"))).send_keys("worker-7")
        driver.find_element(By.ID, "begin").click()
        for k in range(1, 11):
            q = wait.until(lambda d: d.find_element(By.ID, "question") if d.find_element(By.ID, "question")
                           .get_attribute("data-index") == str(k) and d.find_element(By.ID, "yes").is_enabled() else None)
            assert driver.find_element(By.ID, "progress").text == f"Question {k} of 10"
            assert "?worker=worker-7" in driver.current_url
            it = mirror.items[q.get_attribute("data-item")]
            text = driver.find_element(By.ID, "question-text").text
            assert text.startswith(f"Is this location {it.relation} ") and text.endswith("?")
            svg = driver.find_element(By.CSS_SELECTOR, "#map svg")
            assert svg.find_elements(By.CSS_SELECTOR, "circle.location") and svg.find_elements(By.CSS_SELECTOR, "path.landmark")
            if k == 1:
                driver.save_screenshot(str(tmp_path / "study.png"))
            a = it.expected if it.check else ("yes" if k % 3 else "no")
            driver.find_element(By.ID, a).click()
            clicked.append((it, a))
        thanks = wait.until(ec.visibility_of_element_located((By.ID, "thanks")))
        assert "all 10 questions" in thanks.text and not driver.find_element(By.ID, "question").is_displayed()
        assert driver.find_element(By.ID, "error").text == ""
        driver.get(base + "/?worker=keys")  # the id from the URL, the answer from the keyboard
        q = wait.until(lambda d: d.find_element(By.ID, "question") if d.find_element(By.ID, "question").is_displayed() else None)
        assert not driver.find_element(By.ID, "start").is_displayed()
        key_item = mirror.items[q.get_attribute("data-item")]
        driver.find_element(By.TAG_NAME, "body").send_keys("y")
        wait.until(lambda d: d.find_element(By.ID, "question").get_attribute("data-index") == "2")
    finally:
        driver.quit()
        proc.terminate()
        stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "stopped; 11 answers" in stdout, stderr
    assert (tmp_path / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    rows = [json.loads(line) for line in answers.read_text().splitlines()]
    assert rows[-1]["worker"] == "keys" and (rows[-1]["item"], rows[-1]["answer"]) == (key_item.id, "yes")
    rows = rows[:-1]
    assert [(r["item"], r["answer"]) for r in rows] == [(it.id, a) for it, a in clicked]
    assert all(r["worker"] == "worker-7" and isinstance(r["ms"], int) and 0 <= r["ms"] < 60_000 for r in rows)
    checks = [r for r in rows if r["attention_check"]]
    assert len(checks) == 1 and checks[0]["passed"] is True

    r = subprocess.run([sys.executable, "-m", "chatsearch", "study", "export", "--answers", str(answers),
                        "--out", str(out)], capture_output=True, text=True, timeout=120)
    extra = [] if key_item.check else [(key_item, "yes", "keys")]  # a check is not exported
    n, workers = 9 + len(extra), 1 + len(extra)
    assert r.returncode == 0 and f"wrote {n} judgement(s) from {workers} worker(s)" in r.stdout, r.stderr
    assert out.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    crowd = load_crowd_csv(out)
    want = [(it.region, it.landmark, f"{it.x:.2f}", f"{it.y:.2f}", it.relation, w, int(a == "yes"))
            for it, a, w in [(it, a, "worker-7") for it, a in clicked if not it.check] + extra]
    got = [(str(g), str(lm), f"{x:.2f}", f"{y:.2f}", str(rel), str(w), int(lab)) for g, lm, x, y, rel, w, lab in
           zip(crowd.region, crowd.landmark, crowd.x, crowd.y, crowd.relation, crowd.worker, crowd.label)]
    assert got == want and len(got) == n and {lab for *_, lab in got} == {0, 1}
