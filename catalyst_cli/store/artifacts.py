"""The content-addressed artifact store: ``<root>/<stage>/<key>/`` with ``meta.json`` and payload.

Writes are atomic: a build fills a temporary folder in the same store, ``meta.json`` goes in last,
and one ``rename`` publishes it. A per-key file lock makes concurrent processes build a key once;
the others wait and then read the result. A published artifact is trusted only after its files
match the sha256 sums in its ``meta.json``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from filelock import FileLock, Timeout

from catalyst_cli.store.files import CorruptArtifact, read_json, sha256_file, write_json

META = "meta.json"
TMP_PREFIX = ".tmp-"
TRASH_PREFIX = ".trash-"
LOCKS = ".locks"
HOST = socket.gethostname().replace("/", "_")
# A build renews its temporary folder's mtime every LEASE_RENEW_S; gc on another host leaves
# the folder alone until LEASE_S have passed without renewal (room for clock skew and slow I/O).
LEASE_RENEW_S = 60.0
LEASE_S = 15 * 60.0
REQUIRED_META = ("stage", "key", "inputs", "config", "created", "wall_s", "versions", "git",
                 "seed", "files", "summary")


@dataclass(frozen=True)
class Built:
    path: Path
    cached: bool
    seconds: float
    meta: dict


def default_root() -> Path:
    return Path(os.environ.get("CATALYST_OUTPUTS", "outputs")).resolve()


class Store:
    def __init__(self, root: Path | None = None, *, lock_timeout: float = -1):
        self.root = Path(root) if root is not None else default_root()
        self.lock_timeout = lock_timeout
        self._verified: set[tuple[str, str]] = set()

    def path(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def lock(self, stage: str, key: str) -> FileLock:
        folder = self.root / stage / LOCKS
        folder.mkdir(parents=True, exist_ok=True)
        return FileLock(str(folder / f"{key}.lock"), timeout=self.lock_timeout)

    # -- reading -------------------------------------------------------------------------------
    def verify(self, stage: str, key: str) -> dict:
        """Return the artifact's meta if it is complete and every file matches its checksum.

        Raises FileNotFoundError when there is no artifact, CorruptArtifact when it is damaged.
        """
        folder = self.path(stage, key)
        meta_path = folder / META
        if not folder.is_dir():
            raise FileNotFoundError(f"{stage}/{key}")
        name = f"artifact {stage}/{key}"
        if not meta_path.is_file():
            raise CorruptArtifact(f"{name}: meta.json is missing")
        try:
            meta = read_json(meta_path)
        except CorruptArtifact as exc:
            raise CorruptArtifact(f"{name}: meta.json is unreadable") from exc
        missing = [f for f in REQUIRED_META if f not in meta] if isinstance(meta, dict) else ["all"]
        if missing:
            raise CorruptArtifact(f"{name}: meta.json lacks {', '.join(missing)}")
        if meta["stage"] != stage or meta["key"] != key:
            raise CorruptArtifact(f"{name}: meta.json names {meta['stage']}/{meta['key']}")
        if (stage, key) in self._verified:
            return meta
        for file, digest in meta["files"].items():
            payload = folder / file
            if not payload.is_file():
                raise CorruptArtifact(f"{name}: {file} is missing")
            if sha256_file(payload) != digest:
                raise CorruptArtifact(f"{name}: {file} fails its sha256 checksum")
        self._verified.add((stage, key))
        return meta

    def status(self, stage: str, key: str) -> str:
        """'ok', 'missing' or a one-line description of the damage."""
        try:
            self.verify(stage, key)
            return "ok"
        except FileNotFoundError:
            return "missing"
        except CorruptArtifact as exc:
            return str(exc)

    def metas(self, stage: str | None = None) -> list[dict]:
        """Every published artifact's meta (damaged ones are listed with an 'error' field)."""
        out = []
        stages = [stage] if stage else sorted(p.name for p in self.root.glob("*") if p.is_dir())
        for st in stages:
            for folder in sorted((self.root / st).glob("*")):
                if not folder.is_dir() or folder.name.startswith("."):
                    continue
                try:
                    out.append(self.verify(st, folder.name))
                except (CorruptArtifact, FileNotFoundError) as exc:
                    out.append({"stage": st, "key": folder.name, "error": str(exc)})
        return out

    def find(self, key: str) -> Path | None:
        hits = [p for p in self.root.glob(f"*/{key}") if p.is_dir()]
        return hits[0] if hits else None

    # -- writing -------------------------------------------------------------------------------
    def build(self, stage: str, key: str, make: Callable[[Path], dict],
              on_corrupt: Callable[[str], None] = lambda msg: None, force: bool = False) -> Built:
        """Return the artifact, building it with ``make(tmp_dir) -> meta`` when needed.

        ``make`` writes its payload into ``tmp_dir`` and returns the meta without ``files``;
        the store adds the checksums, writes meta.json last and publishes with one rename.
        """
        start = time.perf_counter()
        cached = None if force else self._cached(stage, key, on_corrupt)
        if cached is not None:
            return Built(self.path(stage, key), True, time.perf_counter() - start, cached)
        try:
            with self.lock(stage, key):
                # another process may have built it meanwhile
                cached = None if force else self._cached(stage, key, on_corrupt, locked=True)
                if cached is not None:
                    return Built(self.path(stage, key), True, time.perf_counter() - start, cached)
                meta = self._publish(stage, key, make)
        except Timeout as exc:
            raise CorruptArtifact(f"timed out waiting for another run building {stage}/{key}") from exc
        return Built(self.path(stage, key), False, time.perf_counter() - start, meta)

    def _cached(self, stage, key, on_corrupt, locked: bool = False) -> dict | None:
        try:
            return self.verify(stage, key)
        except FileNotFoundError:
            return None
        except CorruptArtifact as exc:
            if not locked:
                return None  # decided again under the lock
            on_corrupt(f"{exc}; rebuilding")
            self._discard(self.path(stage, key))
            return None

    def _publish(self, stage: str, key: str, make: Callable[[Path], dict]) -> dict:
        final = self.path(stage, key)
        replacing = final.exists()  # --force (a damaged copy was discarded before)
        # The host name in the folder name tells gc on another host to go by the lease instead.
        tmp = final.parent / f"{TMP_PREFIX}{key}-{HOST}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir(parents=True)
        try:
            with _lease(tmp):
                meta = make(tmp)
            meta["files"] = {p.name: sha256_file(p) for p in sorted(tmp.iterdir()) if p.is_file()}
            meta = {"stage": stage, "key": key, **meta}
            write_json(tmp / META, meta)
            if final.exists() and not replacing:
                # Another host published this key meanwhile (flock does not hold across hosts
                # on every shared filesystem; a damaged copy was discarded before the build):
                # keep its artifact, never delete it.
                shutil.rmtree(tmp, ignore_errors=True)
                return self.verify(stage, key)
            if final.exists():  # --force: replace, don't merge
                self._discard(final)
            self._verified.discard((stage, key))
            try:
                os.rename(tmp, final)
            except OSError:
                if not final.is_dir():
                    raise
                shutil.rmtree(tmp, ignore_errors=True)  # published meanwhile, as above
                return self.verify(stage, key)
            _fsync_dir(final.parent)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        self._verified.add((stage, key))
        return meta

    def _discard(self, folder: Path) -> None:
        trash = folder.parent / f"{TRASH_PREFIX}{folder.name}-{uuid.uuid4().hex[:8]}"
        os.rename(folder, trash)
        shutil.rmtree(trash, ignore_errors=True)

    # -- cleaning ------------------------------------------------------------------------------
    def leftovers(self) -> list[Path]:
        """Temporary and trash folders that no live build owns: their key's lock is free and,
        for a build folder, its process is gone (this host) or its lease has expired (another
        host: a free lock there proves nothing where flock is local to each node)."""
        out = []
        for folder in sorted(self.root.glob(f"*/{TMP_PREFIX}*")) + sorted(
                self.root.glob(f"*/{TRASH_PREFIX}*")):
            key = folder.name.split("-")[1]
            if folder.name.startswith(TMP_PREFIX) and _building(folder):
                continue
            lock = self.lock(folder.parent.name, key)
            try:
                lock.acquire(timeout=0)
            except Timeout:
                continue  # a build is running
            lock.release()
            out.append(folder)
        return out

    def remove(self, folder: Path) -> None:
        if folder.name.startswith((TMP_PREFIX, TRASH_PREFIX)):
            shutil.rmtree(folder, ignore_errors=True)
        else:
            self._discard(folder)


@contextlib.contextmanager
def _lease(folder: Path):
    """Renew ``folder``'s mtime every LEASE_RENEW_S while the build runs: its lease."""
    stop = threading.Event()

    def renew():
        while not stop.wait(LEASE_RENEW_S):
            try:
                os.utime(folder)
            except OSError:
                return

    thread = threading.Thread(target=renew, name=f"lease {folder.name}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _building(folder: Path) -> bool:
    """Whether a ``.tmp-<key>-<host>-<pid>-<id>`` folder may belong to a build in progress."""
    parts = folder.name[len(TMP_PREFIX):].split("-")
    if len(parts) < 4:  # no host in the name (an older store): the lock decides
        return False
    host, pid = "-".join(parts[1:-2]), parts[-2]
    if host != HOST:
        try:
            return time.time() - folder.stat().st_mtime < LEASE_S
        except FileNotFoundError:
            return False
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError):
        return False
    except PermissionError:
        return True
    return True


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
