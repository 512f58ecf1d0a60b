#!/bin/sh
# Install the Debian packages terrascene needs that are missing.  As root it
# runs apt-get; otherwise it prints the one sudo line and fails.
missing=""
for p in "$@"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ]; then
  echo "terrascene: installing:$missing" >&2
  apt-get -o DPkg::Lock::Timeout=600 update -qq >&2 &&
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends $missing >&2
else
  echo "terrascene: missing Debian packages. Run:" >&2
  echo "  sudo apt-get install -y --no-install-recommends$missing" >&2
  exit 1
fi
