#!/usr/bin/env bash
# make demo: a master and a small live graph, and what the CLI shows of it.
set -euo pipefail
build=${1:-build}
bin="$build/bin"
work=$(mktemp -d)
cleanup() {
  [[ -n "${launch_pid:-}" ]] && kill -INT "$launch_pid" 2>/dev/null && wait "$launch_pid" 2>/dev/null || true
  [[ -n "${master_pid:-}" ]] && kill -INT "$master_pid" 2>/dev/null && wait "$master_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

say() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

say "starting a master on a free port"
"$bin/modelcap" master --master 'tcp://127.0.0.1:*' >"$work/master.log" 2>&1 &
master_pid=$!
for _ in $(seq 100); do
  grep -q 'listening on' "$work/master.log" 2>/dev/null && break
  sleep 0.05
done
master=$(awk '/listening on/ {print $NF}' "$work/master.log")
[[ -n "$master" ]] || { echo "the master did not start:"; cat "$work/master.log"; exit 1; }
echo "master: $master"
export MODELCAP_MASTER="$master"

say "modelcap launch launch/demo.yaml (talker -> /chatter -> listener)"
"$bin/modelcap" launch launch/demo.yaml >"$work/launch.log" 2>&1 &
launch_pid=$!
for _ in $(seq 200); do
  "$bin/modelcap" topic list 2>/dev/null | grep -q '^/chatter$' && break
  sleep 0.05
done
# Without a publisher, topic echo would wait for one forever: stop here instead.
"$bin/modelcap" topic list 2>/dev/null | grep -q '^/chatter$' || {
  echo "the demo graph did not come up (no /chatter after 10 s); launch log:"
  cat "$work/launch.log"
  exit 1
}

say "modelcap node list";           "$bin/modelcap" node list
say "modelcap topic list -v";       "$bin/modelcap" topic list -v
say "modelcap topic echo /chatter --count 3"; "$bin/modelcap" topic echo /chatter --count 3
say "modelcap topic echo /chatter --count 3 --json"; "$bin/modelcap" topic echo /chatter --count 3 --json
say "modelcap topic hz /chatter";   "$bin/modelcap" topic hz /chatter --reports 2
say "modelcap topic bw /chatter";   "$bin/modelcap" topic bw /chatter --reports 1
say "modelcap topic info /chatter"; "$bin/modelcap" topic info /chatter
say "modelcap graph";               "$bin/modelcap" graph
say "what the nodes printed";       cat "$work/launch.log"

# The segment pipeline (launch/segment_nodes.yaml: segmenter -> feature-detector) on the sample
# capture, in lock-step replay (the same bytes every run), then overlay pictures of its output.
seg_out="$build/demo/segment"
say "segment pipeline: bags/studio_still.mcap -> segmenter -> feature-detector (modelcap bag replay)"
rm -rf "$seg_out"
mkdir -p "$seg_out"
play=() record=()
for v in front left back right; do
  play+=("/camera/$v/image" "/camera/$v/calibration")
  record+=("/silhouette/$v" "/features/$v")
done
"$bin/modelcap" bag replay launch/segment_nodes.yaml bags/studio_still.mcap \
  --play "${play[@]}" --record "${record[@]}" --out "$seg_out/segment.mcap" \
  >"$work/segment.log" 2>&1 || { cat "$work/segment.log"; exit 1; }
grep '^run ' "$work/segment.log"
say "overlays: silhouette border chain coloured by part, landmarks, part limits, body parts"
"$bin/modelcap-feature-overlay" bags/studio_still.mcap "$seg_out/segment.mcap" --out "$seg_out"
echo "open $(cd "$seg_out" && pwd)/sheet_000000.png (all views) or <view>_000000.png"

# The avatar (launch/avatar_nodes.yaml: segmenter -> feature-detector -> avatar-builder) of the
# same capture, in lock-step replay, then its files and a preview picture.
av_out="$build/demo/avatar"
say "avatar: bags/studio_still.mcap -> segmenter -> feature-detector -> avatar-builder (modelcap bag replay)"
rm -rf "$av_out"
mkdir -p "$av_out"
"$bin/modelcap" bag replay launch/avatar_nodes.yaml bags/studio_still.mcap \
  --play "${play[@]}" --record /avatar --out "$av_out/avatar.mcap" \
  >"$work/avatar.log" 2>&1 || { cat "$work/avatar.log"; exit 1; }
grep '^run ' "$work/avatar.log"
"$bin/modelcap" avatar extract "$av_out/avatar.mcap" --images bags/studio_still.mcap --out "$av_out"
echo "open $(cd "$av_out" && pwd)/preview.png (the captured views above, the avatar from 8 directions below);"
echo "avatar.obj + avatar.mtl + texture.png open in any mesh viewer (Blender, MeshLab)"

# The avatar walking, in the formats people load (docs/export.md).
say "export: the sample's avatar walking as glTF, VRML97 H-Anim, BVH and a viewer page"
for f in glb wrl bvh; do
  "$bin/modelcap" export "$av_out/avatar.binpb" --motion walk --frames 100 --out "$build/demo/avatar.$f"
done
"$bin/modelcap" export "$av_out/avatar.binpb" --motion walk --frames 100 --out "$build/demo/viewer.html"
demo_abs=$(cd "$build/demo" && pwd)
echo "open $demo_abs/viewer.html in a browser (orbit with the mouse, play and scrub the walk);"
echo "$demo_abs/avatar.glb loads in three.js or Blender, avatar.wrl in view3dscene or X_ITE, avatar.bvh in any BVH tool"

# The person's motion (launch/track_nodes.yaml: the avatar pipeline -> tracker) through the
# arm-raise sample, in lock-step replay, then that motion on the avatar it was tracked with.
tr_out="$build/demo/track"
say "tracking: bags/studio_arm_raise.mcap -> ... -> avatar-builder -> tracker (modelcap bag replay)"
rm -rf "$tr_out"
mkdir -p "$tr_out"
"$bin/modelcap" bag replay launch/track_nodes.yaml bags/studio_arm_raise.mcap \
  --play "${play[@]}" --record /pose /avatar --out "$tr_out/poses.mcap" \
  >"$work/track.log" 2>&1 || { cat "$work/track.log"; exit 1; }
grep '^run ' "$work/track.log"
"$bin/modelcap" avatar extract "$tr_out/poses.mcap" --out "$tr_out/avatar" >/dev/null
"$bin/modelcap" export "$tr_out/avatar/avatar.binpb" --motion "$tr_out/poses.mcap" --out "$tr_out/tracked.glb"
"$bin/modelcap" export "$tr_out/avatar/avatar.binpb" --motion "$tr_out/poses.mcap" --out "$tr_out/tracked.html"
tr_abs=$(cd "$tr_out" && pwd)
echo "open $tr_abs/tracked.html: the avatar doing the arm raise the tracker measured (100 poses in poses.mcap)"
