#!/usr/bin/env bash
# Screenshots of the Rerun viewer showing an impact recording, rendered in software.
#
#   viz/screenshot.sh [RECORDING.rrd]      (default data/runs/quick/case-000.rrd)
#
# Writes viz/rerun_early.png (the time cursor EARLY_FRAME frames after first contact, default 4)
# and viz/rerun_deformed.png (the cursor on the recording's last frame), each a 1600x900 window
# of the viewer with the recording's own blueprint (the network layout of viz/agglo_network.rbl:
# particles as dots, so that the tensile-bridge network shows), or with the blueprint file
# BLUEPRINT given on the viewer's command line (BLUEPRINT=viz/agglo_spheres.rbl: the particles at
# their own size).
#
# On a fresh Debian 12 it installs what it needs: the apt packages below, and a venv at
# $VENV (default /var/tmp/agglo-viz-venv) with rerun-sdk 0.36.3. Then it starts Xvfb on a free
# display (without the Composite extension: with it the viewer gets a 32-bit window that
# lavapipe never draws into, and the screen stays black), runs the viewer on Vulkan with Mesa's
# lavapipe (llvmpipe, CPU only), sets the time cursor through `rerun viewer-mcp` (the MCP
# server of the viewer, spoken to over stdio), captures the screen with ImageMagick's `import`,
# and stops the viewer and Xvfb. Env: EARLY_FRAME, OUT_DIR (default viz), BLUEPRINT, VENV.
set -euo pipefail

cd "$(dirname "$0")/.."
RRD=${1:-data/runs/quick/case-000.rrd}
EARLY_FRAME=${EARLY_FRAME:-4}
OUT_DIR=${OUT_DIR:-viz}
BLUEPRINT=${BLUEPRINT:-}
VENV=${VENV:-/var/tmp/agglo-viz-venv}
[ -f "$RRD" ] || { echo "no such recording: $RRD" >&2; exit 1; }
[ -z "$BLUEPRINT" ] || [ -f "$BLUEPRINT" ] || { echo "no such blueprint: $BLUEPRINT" >&2; exit 1; }

# 1. Debian packages: X server, screen capture, software Vulkan, python venv.
PKGS="xvfb imagemagick mesa-vulkan-drivers libvulkan1 python3-venv"
missing=$(for p in $PKGS; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || echo "$p"; done)
if [ -n "$missing" ]; then
    echo "installing: $missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

# 2. The venv with the viewer.
if ! "$VENV/bin/rerun" --version 2>/dev/null | grep -q "0\.36\.3"; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q rerun-sdk==0.36.3
fi
"$VENV/bin/rerun" analytics disable >/dev/null

TMP=$(mktemp -d)
XVFB_PID="" VIEWER_PID=""
cleanup() {
    [ -n "$VIEWER_PID" ] && kill -- "-$VIEWER_PID" 2>/dev/null || true
    [ -n "$XVFB_PID" ] && kill "$XVFB_PID" 2>/dev/null || true
    rm -rf "$TMP"
}
trap cleanup EXIT

# 3. Xvfb on a free display (it picks one and writes its number to fd 3).
Xvfb -displayfd 3 -screen 0 1600x900x24 -nolisten tcp -extension COMPOSITE 3>"$TMP/display" 2>"$TMP/xvfb.log" &
XVFB_PID=$!
for _ in $(seq 50); do [ -s "$TMP/display" ] && break; sleep 0.2; done
export DISPLAY=":$(head -1 "$TMP/display")"
echo "Xvfb on $DISPLAY"

# 4. The viewer, in its own process group, on lavapipe, on a free gRPC port.
PORT=$("$VENV/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
# A state dir of its own: the viewer keeps its settings (zoom factor, panels) in
# $XDG_DATA_HOME/rerun/app.ron and would otherwise start from the user's, and change them.
export XDG_DATA_HOME=$TMP/data XDG_RUNTIME_DIR=$TMP/run
mkdir -p -m 700 "$XDG_DATA_HOME" "$XDG_RUNTIME_DIR"
export WGPU_BACKEND=vulkan
LVP=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
[ -f "$LVP" ] && export VK_ICD_FILENAMES=$LVP
setsid "$VENV/bin/rerun" --port "$PORT" --window-size 1600x900 "$RRD" ${BLUEPRINT:+"$BLUEPRINT"} >"$TMP/viewer.log" 2>&1 &
VIEWER_PID=$!

# 5. Drive it: wait for the recording, set the cursor on `t`, capture.
"$VENV/bin/python" - "$PORT" "$EARLY_FRAME" "$OUT_DIR" <<'EOF'
import json, subprocess, sys, time

port, early_frame, out_dir = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
mcp = subprocess.Popen([sys.prefix + "/bin/rerun", "viewer-mcp"], text=True,
                       stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
ids = iter(range(1, 10**6))

def rpc(method, params=None, notify=False):
    msg = {"jsonrpc": "2.0", "method": method, **({"params": params} if params else {})}
    if not notify:
        msg["id"] = next(ids)
    mcp.stdin.write(json.dumps(msg) + "\n")
    mcp.stdin.flush()
    while not notify:
        reply = json.loads(mcp.stdout.readline())
        if reply.get("id") == msg["id"]:
            return reply

def tool(name, **args):
    result = rpc("tools/call", {"name": name, "arguments": args}).get("result", {})
    if result.get("isError"):
        raise RuntimeError(f"{name}: {result}")
    return json.loads(result["content"][0]["text"])

rpc("initialize", {"protocolVersion": "2025-03-26", "capabilities": {},
                   "clientInfo": {"name": "agglo-screenshot", "version": "1"}})
rpc("notifications/initialized", notify=True)
for _ in range(120):                      # the viewer takes a few seconds to listen
    try:
        tool("connect", endpoint=f"http://127.0.0.1:{port}")
        break
    except RuntimeError:
        time.sleep(1)
else:
    sys.exit("could not connect to the viewer")

last = None                               # wait until the recording has loaded whole
for _ in range(300):
    recs = [r for r in tool("viewer_state").get("recordings", [])
            if r["store_id"]["application_id"] == "agglo"]
    lines = {tl["timeline"]: tl for tl in recs[0]["timelines"]} if recs else {}
    now = (lines["t"]["max"], lines["frame"]["max"]) if {"t", "frame"} <= lines.keys() else None
    if now and now == last:
        break
    last = now
    time.sleep(1)
else:
    sys.exit("the recording did not load")
t0, t1, f0, f1 = lines["t"]["min"], lines["t"]["max"], lines["frame"]["min"], lines["frame"]["max"]

# `t` is sampled once per frame at a fixed step, so frame k is at t0 + (k - f0) * step.
shots = {"early": min(f0 + early_frame, f1), "deformed": f1}
tool("hover", pos={"x": 700, "y": 12})    # the pointer on the empty top bar: no tooltips
for name, frame in shots.items():
    t = round(t0 + (t1 - t0) * (frame - f0) / max(f1 - f0, 1))
    tool("set_time", timeline="t", time=t)
    tool("wait_for", min_steps=5, timeout_secs=60)  # let it render a few frames
    time.sleep(2)
    path = f"{out_dir}/rerun_{name}.png"
    subprocess.run(["import", "-window", "root", "-strip", path], check=True)
    print(f"{path}: frame {frame}, t = {t / 1e3:g} µs")
mcp.terminate()
EOF

# 6. Not a black or blank screen: the image has some contrast.
for f in "$OUT_DIR/rerun_early.png" "$OUT_DIR/rerun_deformed.png"; do
    sd=$(convert "$f" -colorspace gray -format "%[fx:standard_deviation]" info:)
    awk -v s="$sd" 'BEGIN { exit !(s > 0.02) }' || { echo "$f looks blank (sd $sd)" >&2; exit 1; }
    echo "$f: $(identify -format '%wx%h' "$f"), $(du -k "$f" | cut -f1) KiB"
done
