#!/bin/sh
# Install Debian's headless-capable Chromium for the report's browser test
# (tests/integration/test_report_browser.py), if it is not there yet.
# Quiet; never fails: without apt-get (or the rights to use it) it prints a note and exits 0,
# and the browser test then skips with that reason.
set -u

if [ -x /usr/bin/chromium ] || command -v chromium >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-chromium: apt-get not available; the browser test will be skipped" >&2
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
    SUDO=""
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO="sudo -n"
else
    echo "install-chromium: not root and no password-less sudo; the browser test will be skipped" >&2
    exit 0
fi
log=$(mktemp 2>/dev/null || echo /tmp/install-chromium.log)
export DEBIAN_FRONTEND=noninteractive
if $SUDO apt-get install -y -qq --no-install-recommends chromium >"$log" 2>&1 \
    || { $SUDO apt-get update -qq >>"$log" 2>&1 \
         && $SUDO apt-get install -y -qq --no-install-recommends chromium >>"$log" 2>&1; }; then
    rm -f "$log"
else
    echo "install-chromium: apt-get could not install chromium (see $log); the browser test will be skipped" >&2
fi
exit 0
