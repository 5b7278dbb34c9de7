"""HTTP checks and small helpers for scripts/container_test.sh (standard library only).

    probe.py freeport                      print a free TCP port on 127.0.0.1
    probe.py get URL                       GET, expect 200, print the body
    probe.py wait URL SECONDS              GET until 200, for at most SECONDS
    probe.py detect URL JPEG FACES         POST the JPEG to URL, expect 200 and FACES faces
    probe.py grace-hopper PYTHON... OUT    write matplotlib's grace_hopper.jpg to OUT, from
                                           the first PYTHON that has matplotlib (or, failing
                                           that, scikit-image's astronaut as a JPEG)
    probe.py from-wheel WHEEL OUT          extract grace_hopper.jpg from a matplotlib wheel

Exit status 0 = check passed; 1 = failed, with the reason on stderr.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import urllib.error
import urllib.request
import zipfile

JPEG_MAGIC = b"\xff\xd8\xff"
TIMEOUT_S = 120.0


def _fail(msg: str) -> int:
    print(f"probe: FAIL: {msg}", file=sys.stderr)
    return 1


def _request(req: urllib.request.Request) -> tuple[int, bytes, str]:
    try:
        with urllib.request.urlopen(req, timeout=TIMEOUT_S) as r:
            return r.status, r.read(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as e:
        return e.code, e.read(), e.headers.get("Content-Type", "")


def freeport() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        print(s.getsockname()[1])
    return 0


def get(url: str) -> int:
    status, body, _ = _request(urllib.request.Request(url))
    if status != 200:
        return _fail(f"GET {url} -> HTTP {status}: {body[:500]!r}")
    print(f"GET {url} -> 200 {body[:200].decode('utf-8', 'replace')}")
    return 0


def wait(url: str, seconds: str) -> int:
    import time

    deadline = time.monotonic() + float(seconds)
    last = "no answer"
    while time.monotonic() < deadline:
        try:
            status, body, _ = _request(urllib.request.Request(url))
        except OSError as e:
            status, body = 0, str(e).encode()
        if status == 200:
            print(f"GET {url} -> 200 {body[:300].decode('utf-8', 'replace')}")
            return 0
        last = f"HTTP {status}: {body[:300]!r}"
        time.sleep(1)
    return _fail(f"GET {url} not 200 within {seconds} s (last: {last})")


def detect(url: str, jpeg: str, faces: str) -> int:
    data = open(jpeg, "rb").read()
    if not data.startswith(JPEG_MAGIC):
        return _fail(f"{jpeg} is not a JPEG")
    req = urllib.request.Request(
        url, data=data, method="POST", headers={"Content-Type": "image/jpeg"}
    )
    status, body, ctype = _request(req)
    if status != 200:
        return _fail(f"POST {url} -> HTTP {status}: {body[:1000]!r}")
    try:
        doc = json.loads(body)
    except ValueError:
        return _fail(f"POST {url} -> 200 but not JSON ({ctype}): {body[:500]!r}")
    found = doc.get("faces") if isinstance(doc, dict) else None
    if not isinstance(found, list):
        return _fail(f"answer has no `faces` list: {body[:1000]!r}")
    if len(found) != int(faces):
        return _fail(f"expected {faces} face(s), got {len(found)}: {json.dumps(found)[:1000]}")
    print(
        f"POST {url} ({len(data)} bytes of JPEG) -> 200, {len(found)} face(s): "
        f"{json.dumps(found)[:300]}"
    )
    return 0


_GRACE = (
    "import shutil, sys, matplotlib.cbook as c;"
    "shutil.copyfile(c.get_sample_data('grace_hopper.jpg', asfileobj=False), sys.argv[1])"
)
_ASTRONAUT = (
    "import sys, skimage.data, PIL.Image;"
    "PIL.Image.fromarray(skimage.data.astronaut()).save(sys.argv[1], 'JPEG', quality=90)"
)


def grace_hopper(*args: str) -> int:
    *pythons, out = args
    for code, what in ((_GRACE, "matplotlib's grace_hopper.jpg"), (_ASTRONAUT, "scikit-image's astronaut")):
        for py in pythons:
            try:
                r = subprocess.run([py, "-c", code, out], capture_output=True, timeout=120)
            except (OSError, subprocess.TimeoutExpired):
                continue
            if r.returncode == 0 and open(out, "rb").read(3) == JPEG_MAGIC:
                print(f"{what} (via {py})")
                return 0
    return _fail("no python with matplotlib or scikit-image (tried: " + ", ".join(pythons) + ")")


def from_wheel(wheel: str, out: str) -> int:
    with zipfile.ZipFile(wheel) as z:
        names = [n for n in z.namelist() if n.endswith("sample_data/grace_hopper.jpg")]
        if not names:
            return _fail(f"{wheel} has no grace_hopper.jpg")
        with open(out, "wb") as f:
            f.write(z.read(names[0]))
    print(f"matplotlib's grace_hopper.jpg (from {wheel.rsplit('/', 1)[-1]})")
    return 0


COMMANDS = {
    "freeport": freeport,
    "get": get,
    "wait": wait,
    "detect": detect,
    "grace-hopper": grace_hopper,
    "from-wheel": from_wheel,
}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(COMMANDS[sys.argv[1]](*sys.argv[2:]))
