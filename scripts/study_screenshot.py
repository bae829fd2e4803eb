"""Screenshot of the `chatsearch study` page (docs/study.png) in headless chromium.

    .venv/bin/python scripts/study_screenshot.py [--out docs/study.png]

Serves a study in-process on a free port with a throw-away answers file, answers a worker's first
two questions, and photographs the third. Needs Debian's chromium and chromium-driver
(`make install`) and selenium (the test extra)."""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
from pathlib import Path

from chatsearch.lab.study import Study
from chatsearch.lab.study_server import make_server

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "study.png"))
    ap.add_argument("--region", default="helsinki-paasivuorenkatu")
    ap.add_argument("--relations", default="behind,in front of,near,across from")
    args = ap.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    with tempfile.TemporaryDirectory() as tmp:
        study = Study([args.region], args.relations.split(","), Path(tmp) / "study.jsonl", per_worker=20)
        worker = next(w for w in (f"demo-{k}" for k in range(100))
                      if not any(study._plan(w)[0] & {0, 1, 2}))  # three judged questions first
        for _ in range(2):
            study.record(worker, study.next_item(worker).id, "yes", 2000)
        srv = make_server(study, "127.0.0.1", 0)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        opts = webdriver.ChromeOptions()
        opts.binary_location = "/usr/bin/chromium"
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=760,930",
                  "--hide-scrollbars", "--disable-background-networking"):
            opts.add_argument(a)
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
        try:
            driver.get(f"http://127.0.0.1:{srv.server_port}/?worker={worker}")
            WebDriverWait(driver, 30).until(lambda d: d.find_element(By.ID, "question").get_attribute("data-index") == "3")
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            driver.find_element(By.TAG_NAME, "main").screenshot(args.out)
        finally:
            driver.quit()
            srv.shutdown()
            srv.server_close()
    print(f"screenshot -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
