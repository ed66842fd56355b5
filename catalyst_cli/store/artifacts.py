"""The content-addressed artifact store: ``<root>/<stage>/<key>/`` with ``meta.json`` and payload.

Writes are atomic: a build fills a temporary folder in the same store, ``meta.json`` goes in last,
and one ``rename`` publishes it (a rebuild swaps the new folder with the old one in one step, so a
reader never finds neither). A per-key file lock makes concurrent processes build a key once;
the others wait and then read the result. A published artifact is trusted only after its files
match the sha256 sums in its ``meta.json``. The reports ``reproduce`` publishes live in
``<root>/report/`` (see ``publish_report``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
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

from catalyst_cli.errors import RuntimeFailure
from catalyst_cli.store.files import CorruptArtifact, read_json, sha256_file, write_json

META = "meta.json"
TMP_PREFIX = ".tmp-"
TRASH_PREFIX = ".trash-"
LOCKS = ".locks"
REPORTS = "report"  # <root>/report/<name>/ holds published reports, not artifacts
LATEST = "latest"
HOST = socket.gethostname().replace("/", "_")
# A build renews its temporary folder's mtime every LEASE_RENEW_S; gc on another host leaves
# the folder alone until LEASE_S have passed without renewal (room for clock skew and slow I/O).
LEASE_RENEW_S = 60.0
LEASE_S = 15 * 60.0
REQUIRED_META = ("stage", "key", "inputs", "config", "created", "wall_s", "versions", "git",
                 "seed", "files", "summary")


class LockTimeout(RuntimeFailure):
    """Another process held an artifact's lock for longer than the store waits (exit 1)."""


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

    def _holding(self, lock: FileLock, what: str):
        """Acquire ``lock``, record who holds it beside it, and raise LockTimeout on timeout."""
        owner = Path(f"{lock.lock_file}.owner")
        try:
            lock.acquire()
        except Timeout as exc:
            raise LockTimeout(f"timed out after {self.lock_timeout:g} s waiting for the lock "
                              f"{lock.lock_file} ({what}); {_owner_text(owner)}") from exc
        try:
            owner.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                         "since": time.strftime("%Y-%m-%dT%H:%M:%S")}))
        except OSError:  # the note only improves a message
            pass
        return _Held(lock, owner)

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

    def stages(self) -> list[str]:
        """The stage folders under the root (not report/, not hidden folders)."""
        return sorted(p.name for p in self.root.glob("*")
                      if p.is_dir() and p.name != REPORTS and not p.name.startswith("."))

    def metas(self, stage: str | None = None) -> list[dict]:
        """Every published artifact's meta (damaged ones are listed with an 'error' field)."""
        out = []
        stages = [stage] if stage else self.stages()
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
        hits = [self.root / st / key for st in self.stages() if (self.root / st / key).is_dir()]
        return hits[0] if hits else None

    def recorded(self, stage: str) -> list[dict]:
        """The meta.json of every artifact of ``stage`` as recorded, without checksums (fast:
        for planning and status, never for trusting a payload). Unreadable ones are skipped."""
        out = []
        for meta_path in sorted((self.root / stage).glob(f"*/{META}")):
            if meta_path.parent.name.startswith("."):
                continue
            try:
                meta = read_json(meta_path)
            except CorruptArtifact:
                continue
            if isinstance(meta, dict):
                out.append(meta)
        return out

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
        with self._holding(self.lock(stage, key), f"another run building {stage}/{key}"):
            # another process may have built it meanwhile
            cached = None if force else self._cached(stage, key, on_corrupt, locked=True)
            if cached is not None:
                return Built(self.path(stage, key), True, time.perf_counter() - start, cached)
            meta = self._publish(stage, key, make)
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
        try:
            # mkdir inside the try: a Ctrl-C just after it must not leave the folder behind
            tmp.mkdir(parents=True)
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
            self._verified.discard((stage, key))
            if final.exists():  # --force: swap the new copy in, so a reader never sees none
                swap_in(tmp, final)
            else:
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

    # -- reports ---------------------------------------------------------------------------------
    def publish_report(self, artifact: Path, name: str) -> Path:
        """Copy a table artifact's folder to ``<root>/report/<name>/`` and point
        ``<root>/report/latest`` at it (a view; the artifact is the record).

        The copy is swapped in whole and the link replaced in one rename, so a reader sees the
        old report or the new one, never half of one; a lock keeps two runs that finish
        together from swapping at once.
        """
        reports = self.root / REPORTS
        reports.mkdir(parents=True, exist_ok=True)
        with self._holding(self.lock(REPORTS, REPORTS), "another run publishing a report"):
            _move_flat_report(reports)
            tmp = reports / f"{TMP_PREFIX}{REPORTS}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
            shutil.copytree(artifact, tmp)
            try:
                swap_in(tmp, reports / name)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
            link = reports / f".{LATEST}-{uuid.uuid4().hex[:8]}"
            os.symlink(name, link)
            os.replace(link, reports / LATEST)
            _fsync_dir(reports)
        return reports / name

    # -- cleaning ------------------------------------------------------------------------------
    def leftovers(self) -> list[Path]:
        """Temporary and trash folders that no live build owns: their key's lock is free and,
        for a build folder, its process is gone (this host) or its lease has expired (another
        host: a free lock there proves nothing where flock is local to each node)."""
        out = []
        for folder in sorted(self.root.glob(f"*/{TMP_PREFIX}*")) + sorted(
                self.root.glob(f"*/{TRASH_PREFIX}*")) + sorted(
                (self.root / REPORTS).glob(f".{LATEST}-*")):
            if folder.name.startswith(f".{LATEST}-"):  # a link a killed publish left
                out.append(folder)
                continue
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
        if folder.is_symlink():
            folder.unlink()
        elif folder.name.startswith((TMP_PREFIX, TRASH_PREFIX)):
            shutil.rmtree(folder, ignore_errors=True)
        else:
            self._discard(folder)


@dataclass
class _Held:
    lock: FileLock
    owner: Path

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.owner.unlink(missing_ok=True)
        self.lock.release()


def _owner_text(owner: Path) -> str:
    try:
        who = json.loads(owner.read_text())
        return (f"held by process {who['pid']} on {who['host']} since {who['since']}; wait for it "
                f"to finish, or end it if it is stuck")
    except (OSError, ValueError, KeyError, TypeError):
        return "the process holding it is not known; wait for it, or end it if it is stuck"


def swap_in(new: Path, final: Path) -> None:
    """Publish folder ``new`` at ``final``, replacing any folder there in one step.

    With an old copy present, Linux's renameat2(RENAME_EXCHANGE) swaps the two atomically and
    the old copy (now at ``new``) is discarded after. Where the exchange is not available
    (another OS or file system) the old copy is renamed aside first, which leaves ``final``
    missing for the instant between two renames.
    """
    if final.exists() and not _exchange(new, final):
        aside = final.parent / f"{TRASH_PREFIX}{final.name}-{uuid.uuid4().hex[:8]}"
        os.rename(final, aside)
        os.rename(new, final)
        shutil.rmtree(aside, ignore_errors=True)
    elif final.exists():
        trash = final.parent / f"{TRASH_PREFIX}{final.name}-{uuid.uuid4().hex[:8]}"
        os.rename(new, trash)  # `new` now holds the old copy
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.rename(new, final)
    _fsync_dir(final.parent)


_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False when the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _move_flat_report(reports: Path) -> None:
    """An older version copied the report straight into report/: move it into a folder of its
    own (``previous-<table key>``) so that the new layout does not mix with it."""
    meta_path = reports / META
    if not meta_path.is_file():
        return
    try:
        key = read_json(meta_path).get("key", "unknown")
    except CorruptArtifact:
        key = "unknown"
    dest = reports / f"previous-{key}"
    dest.mkdir(exist_ok=True)
    for item in list(reports.iterdir()):
        if item.is_file() and not item.is_symlink() and not item.name.startswith("."):
            os.rename(item, dest / item.name)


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
