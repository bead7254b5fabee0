#!/bin/sh
# The packaged unit and journal catalog, checked by systemd's own tools:
#   systemd-analyze verify            no complaint (man pages are checked once
#                                     packaging installs them: --man=no here)
#   systemd-analyze security --offline=true   overall exposure <= 2.0
#   journalctl --update-catalog       the catalog compiles into a temporary root
#   docs/man                          every config key documented; groff -ww clean
#   framescope@.service               the same, for an instance; and it is
#                                     framescope.service with only the
#                                     instance's changes
#   framescope-oracle.service         the same: verify clean, exposure <= 2.0
#   unit_test.sh SOURCE_DIR FRAMESCOPED FRAMESCOPE_ORACLE
set -eu
src=$1
framescoped=$2
oracle=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# check_unit FILE: systemd-analyze verify is silent, the exposure is <= 2.0.
check_unit() {
  name=$(basename "$1")
  out=$(systemd-analyze verify --man=no "$1" 2>&1) || {
    echo "systemd-analyze verify $name failed:"; echo "$out"; exit 1; }
  if [ -n "$out" ]; then echo "systemd-analyze verify complained about $name:"; echo "$out"; exit 1; fi
  score=$(systemd-analyze security --offline=true --no-pager "$1" 2>&1 |
    sed -n "s/.*Overall exposure level for $name: \([0-9.]*\).*/\1/p")
  echo "$name exposure ${score:-none}"
  awk -v s="${score:-99}" 'BEGIN { exit !(s <= 2.0) }' || { echo "$name exposure ${score:-none} > 2.0"; exit 1; }
}
# verify wants ExecStart= to exist: point it at the binary just built.
sed "s|/usr/bin/framescoped|$framescoped|" "$src/packaging/framescope.service" >"$work/framescope.service"
check_unit "$work/framescope.service"
# The per-camera template: the single unit with only the instance's
# changes (the sed below is how it was made), and clean for an instance.
sed -e '1i # One framescoped per camera: framescope@NAME.service runs /etc/framescope/NAME.toml,\n# whose store.dir and control.socket must be its own (docs/operations.md,\n# "Several cameras"); a second daemon on one store.dir is refused. Generated\n# from framescope.service: tests/packaging/unit_test.sh checks that the two\n# differ only in what the instance name changes.' \
  -e 's|^Description=FrameScope: |Description=FrameScope camera %i: |' \
  -e 's|--config /etc/framescope/framescope.toml|--config /etc/framescope/%i.toml|' \
  -e 's|^StateDirectory=framescope$|StateDirectory=framescope/%i|' \
  -e 's|^RuntimeDirectory=framescope$|RuntimeDirectory=framescope/%i|' \
  "$src/packaging/framescope.service" | diff - "$src/packaging/framescope@.service" || {
  echo "framescope@.service has drifted from framescope.service (regenerate it with the sed above)"; exit 1; }
sed "s|/usr/bin/framescoped|$framescoped|" "$src/packaging/framescope@.service" >"$work/framescope@front.service"
check_unit "$work/framescope@front.service"
# The oracle's unit, the same way.
sed "s|/usr/bin/framescope-oracle|$oracle|" "$src/packaging/framescope-oracle.service" \
  >"$work/framescope-oracle.service"
check_unit "$work/framescope-oracle.service"
# The catalog: compiles, and every MESSAGE_ID the daemon logs is in it.
mkdir -p "$work/root/usr/lib/systemd/catalog"
cp "$src/packaging/framescope.catalog" "$work/root/usr/lib/systemd/catalog/"
journalctl --root="$work/root" --update-catalog
[ -s "$work/root/var/lib/systemd/catalog/database" ] || { echo "no catalog database"; exit 1; }
for id in $(sed -n 's/.*kMsg[A-Za-z]* = "\([0-9a-f]\{32\}\)".*/\1/p' "$src/journal/include/framescope/journal/message_ids.h"); do
  grep -q "^-- $id" "$src/packaging/framescope.catalog" || { echo "MESSAGE_ID $id not in the catalog"; exit 1; }
  journalctl --root="$work/root" --list-catalog | grep -q "$id" || { echo "$id not compiled"; exit 1; }
done
# framescope.toml(5) names every key of the schema; the man pages format cleanly.
"$framescoped" --print-schema | cut -f1 | while read -r key; do
  grep -qF ".BR $key " "$src/docs/man/framescope.toml.5" || { echo "framescope.toml.5 lacks $key"; exit 1; }
done
for page in "$src"/docs/man/*.[158]; do
  warnings=$(groff -man -Tutf8 -ww -z "$page" 2>&1)
  [ -z "$warnings" ] || { echo "$page: $warnings"; exit 1; }
done
echo "unit, catalog and man pages ok"
