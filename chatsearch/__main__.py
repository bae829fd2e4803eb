import sys

from chatsearch.cli import main

sys.exit(main())
