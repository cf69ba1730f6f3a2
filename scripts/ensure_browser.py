"""Make the viewer's browser tests runnable: the playwright package and a system Chromium.

``make test`` runs this before pytest. ``tests/test_viewer_browser.py`` drives the page of
``fieldassembly.app.viz.viewer`` in headless Chromium through Playwright's Python API, using the
system's Chromium (``playwright install`` downloads a browser build of its own, which this project
does not rely on).

What it does, in order:

1. Checks that ``playwright`` can be imported; if not, says to install the test extras and exits 1
   (it never installs Python packages itself).
2. Looks for Chromium: ``$FIELDASSEMBLY_CHROMIUM`` when set (then only there), else
   ``/usr/bin/chromium``, else ``chromium`` or ``chromium-browser`` on the PATH.
3. If none is found and this runs as root where ``apt-get`` exists, runs ``apt-get update`` once
   and ``apt-get install -y chromium``, then looks again. Otherwise it prints the commands to run
   and exits 1.
4. Launches the browser once through Playwright, headless, to prove the pair works (skip with
   ``--no-launch``), and prints the browser's path and version.

Exit status: 0 when the browser tests can run, 1 when they cannot (with what to do on stderr).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys

ENV_VAR = "FIELDASSEMBLY_CHROMIUM"
CANDIDATES = ("/usr/bin/chromium",)
ON_PATH = ("chromium", "chromium-browser")
LAUNCH_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--no-first-run", "--disable-quic"]
INSTALL_EXTRAS = "python -m pip install -e '.[test]'   (from the repository root, in its .venv)"


def find_chromium() -> str | None:
    """The Chromium executable the browser tests use, or None.

    ``$FIELDASSEMBLY_CHROMIUM`` wins when set (and is then the only place looked at); otherwise
    ``/usr/bin/chromium``, then ``chromium`` or ``chromium-browser`` on the PATH.
    """
    chosen = os.environ.get(ENV_VAR)
    if chosen:
        return chosen if os.path.isfile(chosen) and os.access(chosen, os.X_OK) else None
    for path in CANDIDATES:
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    for name in ON_PATH:
        found = shutil.which(name)
        if found:
            return found
    return None


def playwright_missing() -> str | None:
    """Why ``playwright.sync_api`` cannot be imported, or None when it can."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        return str(exc)
    return None


def _fail(message: str) -> int:
    print(f"ensure_browser: {message}", file=sys.stderr)
    return 1


def _apt_install() -> bool:
    """``apt-get update`` once, then ``apt-get install -y chromium``; True when both succeed."""
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for command in (["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
        print(f"ensure_browser: running {' '.join(command)}", flush=True)
        if subprocess.run(command, env=env).returncode != 0:
            return False
    return True


def _launch(executable: str) -> str:
    """Launch the browser headless through Playwright once; return its version."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=executable, args=LAUNCH_ARGS)
        try:
            page = browser.new_page()
            page.set_content("<p id='probe'>ok</p>")
            if page.inner_text("#probe") != "ok":
                raise RuntimeError("the page did not render")
            return browser.version
        finally:
            browser.close()


def main(argv: list[str] | None = None) -> int:
    """Check, and where possible install, what the browser tests need; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-launch", action="store_true", help="do not start the browser to check it")
    args = parser.parse_args(argv)

    why = playwright_missing()
    if why is not None:
        return _fail(f"the playwright Python package is missing ({why}); install the test extras: {INSTALL_EXTRAS}")

    executable = find_chromium()
    if executable is None and os.environ.get(ENV_VAR):
        return _fail(f"${ENV_VAR} is {os.environ[ENV_VAR]!r}, which is not an executable file; point it at a "
                     "Chromium or Chrome executable, or unset it to use the system Chromium")
    if executable is None:
        is_root = hasattr(os, "geteuid") and os.geteuid() == 0
        if is_root and shutil.which("apt-get"):
            if not _apt_install():
                return _fail("apt-get could not install chromium; install it by hand "
                             "(apt-get update && apt-get install -y chromium) or set "
                             f"${ENV_VAR} to a Chromium executable")
            executable = find_chromium()
        if executable is None:
            return _fail("no Chromium found (looked at /usr/bin/chromium and for chromium / chromium-browser on "
                         f"the PATH). Install it: sudo apt-get update && sudo apt-get install -y chromium "
                         f"(Debian, Ubuntu), or set ${ENV_VAR}=/path/to/chromium")

    if args.no_launch:
        print(f"ensure_browser: playwright is installed; Chromium at {executable}")
        return 0
    try:
        version = _launch(executable)
    except Exception as exc:  # any launch failure is reported the same way: what failed and where
        return _fail(f"Chromium at {executable} did not start under playwright: {exc}")
    print(f"ensure_browser: playwright drives Chromium {version} at {executable}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
