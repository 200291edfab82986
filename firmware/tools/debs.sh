#!/bin/sh
# The Debian packages the firmware build and its simavr harness need: installed when missing and we are
# root (CI on a fresh Debian 12), otherwise named exactly, with the command that installs them.
set -eu
DEBS="gcc-avr avr-libc simavr libsimavr-dev libelf-dev"
missing=""
for p in $DEBS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "firmware: installing missing Debian packages:$missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
    exit 0
fi
echo "firmware: missing Debian packages:$missing" >&2
echo "firmware: install them with: sudo apt-get install -y$missing" >&2
exit 1
