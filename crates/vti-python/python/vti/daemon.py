"""Start and stop a VTI daemon (`vti serve`) from Python, for scripts and tests.

    with vti.Daemon(config_toml) as d:
        client = vti.Client(d.instance, "my-tire")

The daemon runs as a child process with its log in `log_path`; leaving the block (or `stop()`)
sends it SIGINT, waits for it to write its snapshot and exit, and kills it after `stop_timeout_s`.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Optional, Union


def find_vti(vti_bin: Optional[Union[str, Path]] = None) -> Path:
    """The `vti` binary: `vti_bin`, else $VTI_BIN, else `vti` on PATH, else a build in the
    repository this package was installed from (target/release, then target/debug)."""
    candidates = []
    if vti_bin:
        candidates.append(Path(vti_bin))
    if os.environ.get("VTI_BIN"):
        candidates.append(Path(os.environ["VTI_BIN"]))
    on_path = shutil.which("vti")
    if on_path:
        candidates.append(Path(on_path))
    here = Path(__file__).resolve()
    for root in [Path.cwd(), *here.parents]:
        candidates += [root / "target" / "release" / "vti", root / "target" / "debug" / "vti"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise FileNotFoundError(
        "no `vti` binary: pass vti_bin=, set VTI_BIN, put `vti` on PATH, or build it with "
        "`cargo build --release -p vti-cli` in the VTI repository"
    )


class Daemon:
    """A `vti serve` child process on a config given as TOML text or a file."""

    def __init__(
        self,
        config: Union[str, Path, None] = None,
        instance: Optional[str] = None,
        vti_bin: Optional[Union[str, Path]] = None,
        log_path: Optional[Union[str, Path]] = None,
        stop_timeout_s: float = 30.0,
    ) -> None:
        self.vti = find_vti(vti_bin)
        self._tmp = tempfile.TemporaryDirectory(prefix="vti-daemon-")
        if config is None:
            self.config_path: Optional[Path] = None
        elif isinstance(config, Path) or (isinstance(config, str) and "\n" not in config and config.endswith(".toml")):
            self.config_path = Path(config)
        else:
            self.config_path = Path(self._tmp.name) / "daemon.toml"
            self.config_path.write_text(str(config))
        self.instance = instance or f"py-{os.getpid()}-{int(time.time() * 1e3) % 100000}"
        self.log_path = Path(log_path) if log_path else Path(self._tmp.name) / "daemon.log"
        self.stop_timeout_s = stop_timeout_s
        self.proc: Optional[subprocess.Popen] = None

    def start(self) -> "Daemon":
        args = [str(self.vti), "serve", "--instance", self.instance]
        if self.config_path is not None:
            args += ["--config", str(self.config_path)]
        log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()
        return self

    def client(self, name: str = "python", timeout_s: float = 30.0):
        """A `vti.Client` of this daemon once it serves; RuntimeError with the log's tail if it
        exits first (a bad config), `vti.NoDaemon` if it does not serve within `timeout_s`."""
        from ._vti import Client, NoDaemon

        deadline = time.monotonic() + timeout_s
        while True:
            self.check()
            try:
                return Client(self.instance, name, 0.25)
            except NoDaemon:
                if time.monotonic() > deadline:
                    raise

    def check(self) -> None:
        """Raises RuntimeError with the log's tail if the daemon has exited."""
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(f"the VTI daemon exited with status {self.proc.returncode}:\n{self.log()[-3000:]}")

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def stop(self) -> int:
        """SIGINT, wait, then kill; returns the exit status."""
        if self.proc is None:
            return 0
        p, self.proc = self.proc, None
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def __enter__(self) -> "Daemon":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:
        if getattr(self, "proc", None) is not None and self.proc.poll() is None:
            self.proc.kill()
