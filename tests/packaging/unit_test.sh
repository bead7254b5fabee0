#!/bin/sh
# The packaged unit and journal catalog, checked by systemd's own tools:
#   systemd-analyze verify            no complaint (man pages are checked once
#                                     packaging installs them: --man=no here)
#   systemd-analyze security --offline=true   overall exposure <= 2.0
#   journalctl --update-catalog       the catalog compiles into a temporary root
#   docs/man                          every config key documented; groff -ww clean
#   framescope-oracle.service         the same: verify clean, exposure <= 2.0
#   unit_test.sh SOURCE_DIR FRAMESCOPED FRAMESCOPE_ORACLE
set -eu
src=$1
framescoped=$2
oracle=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# verify wants ExecStart= to exist: point it at the binary just built.
sed "s|/usr/bin/framescoped|$framescoped|" "$src/packaging/framescope.service" >"$work/framescope.service"
out=$(systemd-analyze verify --man=no "$work/framescope.service" 2>&1) || {
  echo "systemd-analyze verify failed:"; echo "$out"; exit 1; }
if [ -n "$out" ]; then echo "systemd-analyze verify complained:"; echo "$out"; exit 1; fi
score=$(systemd-analyze security --offline=true --no-pager "$work/framescope.service" 2>&1 |
  sed -n 's/.*Overall exposure level for framescope.service: \([0-9.]*\).*/\1/p')
[ -n "$score" ] || { echo "no exposure score"; exit 1; }
echo "exposure $score"
awk -v s="$score" 'BEGIN { exit !(s <= 2.0) }' || { echo "exposure $score > 2.0"; exit 1; }
# The oracle's unit, the same way.
sed "s|/usr/bin/framescope-oracle|$oracle|" "$src/packaging/framescope-oracle.service" \
  >"$work/framescope-oracle.service"
out=$(systemd-analyze verify --man=no "$work/framescope-oracle.service" 2>&1) || {
  echo "systemd-analyze verify framescope-oracle.service failed:"; echo "$out"; exit 1; }
if [ -n "$out" ]; then echo "verify complained about framescope-oracle.service:"; echo "$out"; exit 1; fi
score=$(systemd-analyze security --offline=true --no-pager "$work/framescope-oracle.service" 2>&1 |
  sed -n 's/.*Overall exposure level for framescope-oracle.service: \([0-9.]*\).*/\1/p')
echo "oracle exposure $score"
awk -v s="${score:-99}" 'BEGIN { exit !(s <= 2.0) }' || { echo "oracle exposure ${score:-none} > 2.0"; exit 1; }
# The catalog: compiles, and every MESSAGE_ID the daemon logs is in it.
mkdir -p "$work/root/usr/lib/systemd/catalog"
cp "$src/packaging/framescope.catalog" "$work/root/usr/lib/systemd/catalog/"
journalctl --root="$work/root" --update-catalog
[ -s "$work/root/var/lib/systemd/catalog/database" ] || { echo "no catalog database"; exit 1; }
for id in $(sed -n 's/.*kMsg[A-Za-z]* = "\([0-9a-f]\{32\}\)".*/\1/p' "$src/daemon/message_ids.h"); do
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
