#!/usr/bin/env bash
# docs/figures/demo_page.jpg: the demo page at / after it answered for matplotlib's
# grace_hopper.jpg, as the browser test sees it (Debian's Chromium, headless, 1280 px wide),
# as a JPEG (quality 75, since the eleventh session; 85 before): the PNG was 482 kB of the 5 MB that
# docs/ and loadtests/ may hold, the JPEG at 85 204 kB.
#
#   bash scripts/demo_screenshot.sh [PATH]     # default docs/figures/demo_page.jpg
#
# Needs Chromium (apt-get install chromium) and the test extra (pip install -e ".[test]").
set -euo pipefail
cd "$(dirname "$0")/.."
DIGITAL_EYE_REQUIRE_BROWSER=1 DIGITAL_EYE_SCREENSHOT="${1:-docs/figures/demo_page.jpg}" \
    python -m pytest -q -p no:cacheprovider tests/browser/test_demo_page.py -k draws_the_search
