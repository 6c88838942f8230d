#!/usr/bin/env bash
# The command line as a user meets it: exit codes and messages for good and bad input.
set -u
razor="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

expect() {  # expect <exit code> <text in output> <command...>
  local code="$1" text="$2"
  shift 2
  local out
  out=$("$@" 2>&1)
  local rc=$?
  if [ "$rc" -ne "$code" ] || ! grep -qF -- "$text" <<<"$out"; then
    echo "FAIL: $* -> exit $rc (wanted $code), output:"; echo "$out" | head -5
    failures=$((failures + 1))
  fi
}

expect 0 "variant=full" "$razor" --version
expect 0 "base_patches" "$razor" info courtyard --size 1
expect 0 "" "$razor" render courtyard --size 1 --width 32 --height 32 --quality fast --quiet --out "$tmp/a.exr" --png "$tmp/a.png" --stats "$tmp/a.json"
[ -s "$tmp/a.exr" ] && [ -s "$tmp/a.png" ] && grep -q '"frames"' "$tmp/a.json" || { echo "FAIL: render outputs missing"; failures=$((failures + 1)); }
expect 0 "" "$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --quiet --frames 0:2 --out "$tmp/anim.exr" --stats "$tmp/anim.json"
[ -s "$tmp/anim.0002.exr" ] && [ "$(grep -c '"frame":' "$tmp/anim.json")" -eq 3 ] || { echo "FAIL: --frames outputs"; failures=$((failures + 1)); }
expect 1 "missing.json" "$razor" render "$tmp/missing.json" --out "$tmp/x.exr"
expect 1 "not a generator" "$razor" generate nosuchscene --out "$tmp/g"
expect 1 "frames" "$razor" render courtyard --frames 5:2 --out "$tmp/x.exr"
expect 105 "--threads" "$razor" render courtyard --threads 0 --out "$tmp/x.exr"
expect 105 "--quality" "$razor" render courtyard --quality ultra --out "$tmp/x.exr"
expect 109 "nosuchflag" "$razor" render courtyard --nosuchflag
printf '{ "camera": { "eye": [0, 0, ' > "$tmp/truncated.json"
expect 1 "truncated.json" "$razor" render "$tmp/truncated.json" --out "$tmp/x.exr"
expect 0 "" "$razor" generate shadow_wall --size 1 --out "$tmp/exported"
expect 0 "base_patches" "$razor" info "$tmp/exported/scene.json"

if [ "$failures" -ne 0 ]; then echo "$failures CLI checks failed"; exit 1; fi
echo "all CLI checks passed"
