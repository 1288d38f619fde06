"""``python -m skin_bringup.session``: the session command without its installed script."""

import sys

from skin_bringup.session.session_cli import main

main(sys.argv[1:])
