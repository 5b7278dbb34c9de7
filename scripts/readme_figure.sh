#!/usr/bin/env bash
# Make docs/figures/trace_grace_hopper.png: start the service on a free local port, POST
# matplotlib's grace_hopper.jpg to /v1/detect/visualize, save the PNG, stop the service.
#   bash scripts/readme_figure.sh            (needs the project installed, with matplotlib)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
JPEG=$($PY -c "import matplotlib.cbook as c; print(c.get_sample_data('grace_hopper.jpg').name)")
PORT=$($PY -c "import socket; s=socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
digital-eye serve --host 127.0.0.1 --port "$PORT" --workers 1 > /tmp/readme_figure_server.log 2>&1 &
PID=$!
trap 'kill $PID 2>/dev/null || true' EXIT
for _ in $(seq 1 300); do
  curl -sf "http://127.0.0.1:$PORT/readyz" > /dev/null && break
  sleep 1
done
curl -sf -F "image=@$JPEG" -o docs/figures/trace_grace_hopper.png "http://127.0.0.1:$PORT/v1/detect/visualize"
# re-encoded with a 256-colour palette (Pillow's median cut, dithered) to keep docs/ under its
# 5 MB: 700 -> 285 kB (losslessly, with Pillow's optimize alone, 600 kB)
$PY -c "from PIL import Image; p = 'docs/figures/trace_grace_hopper.png'; Image.open(p).convert('RGB').quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG).save(p, optimize=True)"
curl -sf -F "image=@$JPEG" "http://127.0.0.1:$PORT/v1/detect?trace=false"; echo
echo "wrote docs/figures/trace_grace_hopper.png"
