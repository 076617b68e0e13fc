#!/bin/sh
# The independent test set, full run: generate, run the real tools, print the Markdown tables.
exec /usr/bin/python3 "$(dirname "$0")/measure.py" "$@"
