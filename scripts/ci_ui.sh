#!/usr/bin/env bash
# Install what the web UI (artmap[ui]) and its browser tests need. Idempotent; run as root.
# - Python: fastapi, uvicorn, websockets, pillow (the [ui] extra), httpx (TestClient), playwright
#   (the Python package only: the tests drive Debian's chromium; never `playwright install`).
# - Debian: chromium (+ a font so the screenshot has readable text).
# Usage: bash scripts/ci_ui.sh   (then: python -m pytest tests/ui tests/core/test_goal.py)
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python}
"$PY" -m pip install --quiet 'fastapi>=0.110' 'uvicorn>=0.29' 'websockets>=12' 'pillow>=10' \
  'httpx>=0.27' 'playwright>=1.40'

if ! command -v chromium >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null
fi

# Check that Playwright can drive this chromium (no browser download involved).
"$PY" - <<'PYEOF'
import tempfile
from playwright.sync_api import sync_playwright

args = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
with sync_playwright() as p:
    ctx = p.chromium.launch_persistent_context(
        tempfile.mkdtemp(prefix="artmap-chromium-"), executable_path="/usr/bin/chromium",
        args=args, headless=True)
    print("chromium", ctx.browser.version if ctx.browser else "ok", "driven by playwright")
    ctx.close()
PYEOF
