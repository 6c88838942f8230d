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
# Traversal counters are the counters variant's alone (variants/counters.cmake).
! grep -q '"traversal"' "$tmp/a.json" || { echo "FAIL: a traversal object in the stats of a variant that does not count"; failures=$((failures + 1)); }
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


# Issue 14, bad input: sizes a user sets are checked before anything is allocated.
expect 1 "film 32768x32768 has 1073741824 pixels, over the limit of 268435456" \
  "$razor" render courtyard --size 1 --width 32768 --height 32768 --quiet --out "$tmp/huge.exr"
[ ! -e "$tmp/huge.exr" ] || { echo "FAIL: a refused film left its --out file"; failures=$((failures + 1)); }
mkdir -p "$tmp/hugeface"
python3 -c 'import sys; sys.stdout.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf" + " 1 2 3" * 3333334 + "\n")' > "$tmp/hugeface/face.obj"
cat > "$tmp/hugeface/scene.json" <<'JSON'
{"nodes": [{"name": "fan", "mesh": {"file": "face.obj"}}], "lights": [{"type": "point", "position": [0, 0, 3]}]}
JSON
expect 1 "face.obj:4: a face of 10000002 vertices is over the limit of 65535" \
  "$razor" render "$tmp/hugeface/scene.json" --width 8 --height 8 --quiet --out "$tmp/face.exr"
[ ! -e "$tmp/face.exr" ] || { echo "FAIL: a refused face left its --out file"; failures=$((failures + 1)); }

# Outputs appear only when the whole run succeeded: a --stats path that cannot be written
# leaves no --out or --png file (and no temporaries) behind.
expect 1 "--stats '$tmp/no/such/dir/s.json': the directory '$tmp/no/such/dir' does not exist" \
  "$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --quiet --out "$tmp/kept.exr" \
  --png "$tmp/kept.png" --stats "$tmp/no/such/dir/s.json"
expect 1 "is a directory" "$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --quiet \
  --out "$tmp/kept.exr" --stats "$tmp"
[ ! -e "$tmp/kept.exr" ] && [ ! -e "$tmp/kept.png" ] || { echo "FAIL: a failed --stats left --out/--png behind"; failures=$((failures + 1)); }
! ls -A "$tmp" | grep -q razor- || { echo "FAIL: temporaries left: $(ls -A "$tmp")"; failures=$((failures + 1)); }
expect 0 "" "$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --quiet --frames 0:1 \
  --out "$tmp/staged.exr" --stats "$tmp/staged.json"
[ -s "$tmp/staged.0000.exr" ] && [ -s "$tmp/staged.0001.exr" ] && [ -s "$tmp/staged.json" ] &&
  ! ls -A "$tmp" | grep -q razor- || { echo "FAIL: staged outputs not moved into place"; failures=$((failures + 1)); }

# Issue 14, effects: counts of 0 mean no rays (the effect off), not a floor of one.
expect 0 "0: none, ambient occlusion off" "$razor" render --help
expect 0 "" "$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --quiet --ao-rays 0 \
  --shadow-rays 0 --stats "$tmp/zero.json"
python3 - "$tmp/zero.json" <<'PY' || { echo "FAIL: --ao-rays 0 / --shadow-rays 0 cast rays"; failures=$((failures + 1)); }
import json, sys
run = json.load(open(sys.argv[1]))
assert run["ao_rays"] == 0 and run["shadow_rays"] == 0, (run["ao_rays"], run["shadow_rays"])
assert "ambient_occlusion" not in run["effects"] and "soft_shadows" not in run["effects"], run["effects"]
rays = run["frames"][0]["rays"]
assert rays["camera"] > 0 and rays["ambient_occlusion"] == 0 and rays["area_shadow"] == 0, rays
PY
expect 105 "--ao-rays" "$razor" render courtyard --ao-rays -1 --out "$tmp/x.exr"

# Issue 18: the sampling error without a reference (the two half images, the per-pixel
# estimate, the stats), and a progressive render to a target error.
expect 0 "" "$razor" render courtyard --size 1 --width 16 --height 16 --quality balanced --quiet --frames 0:1 \
  --out "$tmp/e.exr" --half-images "$tmp/h.exr" --error-image "$tmp/err.exr" --stats "$tmp/e.json"
[ -s "$tmp/h.a.0001.exr" ] && [ -s "$tmp/h.b.0001.exr" ] && [ -s "$tmp/err.0000.exr" ] ||
  { echo "FAIL: --half-images / --error-image outputs missing"; failures=$((failures + 1)); }
python3 - "$tmp/e.json" <<'PY' || { echo "FAIL: sampling_error in the stats"; failures=$((failures + 1)); }
import json, sys
for frame in json.load(open(sys.argv[1]))["frames"]:
    e = frame["sampling_error"]
    assert e["available"] and e["samples_a"] == 2 and e["samples_b"] == 2 and e["relmse"] > 0, e
    assert e["halves"] == "strata_checkerboard" and "target_error" not in frame and frame["spp"] == 4, frame
PY
out=$("$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --target-error 0.01 --stats "$tmp/t.json" 2>&1)
grep -qE "frame 0 pass 1: \+2 spp at [0-9]+ shadow, [0-9]+ AO rays \(2 spp in all\), estimated relmse" <<<"$out" || { echo "FAIL: no progress line: $out"; failures=$((failures + 1)); }
python3 - "$tmp/t.json" <<'PY' || { echo "FAIL: target_error in the stats"; failures=$((failures + 1)); }
import json, sys
run = json.load(open(sys.argv[1]))
frame = run["frames"][0]
t, e = frame["target_error"], frame["sampling_error"]
assert run["spp"] is None and frame["spp"] == t["spp"], (run["spp"], frame["spp"])  # chosen per frame
assert t["reached"] and t["metric"] == "relmse" and t["target"] == 0.01 and t["spp"] == t["passes"][-1]["spp"], t
assert e["halves"] == "independent_sequences" and e["relmse"] <= 0.01 and e["samples_a"] + e["samples_b"] == t["spp"], e
# Every pass's counts, and the counts it settled on: the last pass's.
assert sum(p["pass_spp"] for p in t["passes"]) == t["spp"], t
assert all(p["shadow_rays"] >= 1 and p["ao_rays"] >= 1 for p in t["passes"]), t
assert (t["shadow_rays"], t["ao_rays"]) == (t["passes"][-1]["shadow_rays"], t["passes"][-1]["ao_rays"]), t
PY
# A count given stays as given; the other is the plan's to choose.
"$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --target-error 0.003 --shadow-rays 3 --quiet --stats "$tmp/g.json"
python3 - "$tmp/g.json" <<'PY' || { echo "FAIL: --shadow-rays under --target-error"; failures=$((failures + 1)); }
import json, sys
t = json.load(open(sys.argv[1]))["frames"][0]["target_error"]
assert all(p["shadow_rays"] == 3 for p in t["passes"]), t
PY
# The level of detail's error in the image's terms beside the sampling error.
"$razor" render courtyard --size 1 --width 16 --height 16 --quality fast --spp 2 --geometric-error-probes 4 --quiet --stats "$tmp/geo.json"
python3 - "$tmp/geo.json" <<'PY' || { echo "FAIL: geometric error in the image's terms"; failures=$((failures + 1)); }
import json, sys
f = json.load(open(sys.argv[1]))["frames"][0]
g, e = f["geometric_error"], f["estimated_error"]
assert g["radiance_probes"] == 16 and g["samples_per_probe"] == 8 and abs(g["relmse"]) < 1e-6, g  # flat boxes
assert e["sampling_relmse"] == f["sampling_error"]["relmse"] and e["geometric_relmse"] == g["relmse"], e
PY
expect 105 "--geometric-error-samples" "$razor" render courtyard --geometric-error-probes 4 --geometric-error-samples 1 --out "$tmp/x.exr"
expect 1 "--target-error 0: expected a relative MSE above 0" "$razor" render courtyard --target-error 0 --out "$tmp/x.exr"
expect 1 "--target-error -1: expected a relative MSE above 0" "$razor" render courtyard --target-error -1 --out "$tmp/x.exr"
expect 1 "--metric flip: the renderer estimates relmse only" "$razor" render courtyard --target-error 0.01 --metric flip --out "$tmp/x.exr"
expect 1 "--metric relmse: give it with --target-error" "$razor" render courtyard --metric relmse --out "$tmp/x.exr"
expect 1 "--spp and --target-error" "$razor" render courtyard --target-error 0.01 --spp 4 --out "$tmp/x.exr"
expect 1 "need at least 2 samples per pixel" "$razor" render courtyard --size 1 --quality fast --half-images "$tmp/x.exr"
[ ! -e "$tmp/x.a.exr" ] || { echo "FAIL: a refused --half-images left its files"; failures=$((failures + 1)); }

if [ "$failures" -ne 0 ]; then echo "$failures CLI checks failed"; exit 1; fi
echo "all CLI checks passed"
