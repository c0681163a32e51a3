"""``collector build`` on real engines and real object storage, all on loopback: a Dask
LocalCluster, a scheduler and workers started with Dask's own CLI (one killed mid-build), and an
S3 API served by moto's server; ``memory://`` for the fast checks of the store layer."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from collector.app.build.resume import owner, remove_stale, up_to_date
from collector.app.build.sources import find_remote_recordings
from collector.io.store import FsspecStore, contains, open_store, redact
from collector.model.dataset import STAMP_NAME, BuildStamp, DatasetIndex, RecordingEntry
from collector.testing.simulate import simulate

distributed = pytest.importorskip("distributed", reason="the dask extra is not installed")
fsspec = pytest.importorskip("fsspec", reason="the cloud extra is not installed")

#: The walks of the judged build: 8 short simulated ones (one with a tracking gap: 2 segments).
N_WALKS = 8
DEADLINE_S = 300.0
#: Files whose bytes record where and when they were written; everything else must be equal.
PLACE_AND_TIME = {"build.json", "manifest.json", "report.json", "report.html"}


def collector_cmd(*args: object) -> list[str]:
    return [sys.executable, "-m", "collector", *(str(a) for a in args)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("raw8")
    for i in range(N_WALKS):
        extra = {"gap_s": 2.0} if i == 3 else {}
        simulate(root / f"walk_{i}", minutes=0.3, seed=200 + i, **extra)
    return root


@pytest.fixture(scope="module")
def local_build(walks: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference: the same walks built by local worker processes."""
    ds = tmp_path_factory.mktemp("local") / "ds"
    done = subprocess.run(
        collector_cmd("build", walks, "-o", ds, "--workers", 2, "-q"),
        capture_output=True, text=True, timeout=DEADLINE_S,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return ds


def folder_bytes(ds: Path) -> dict[str, bytes]:
    """Every file of the compiled folders but those that record their place and time."""
    return {
        p.relative_to(ds).as_posix(): p.read_bytes()
        for d in sorted(ds.iterdir())
        if d.is_dir()
        for p in sorted(d.rglob("*"))
        if p.is_file() and p.name not in PLACE_AND_TIME
    }


def view(index: DatasetIndex) -> dict[str, tuple]:
    return {e.name: (e.split, e.fingerprint, e.input_sha256) for e in index.recordings}


def assert_same_dataset(built: Path, reference: Path) -> None:
    assert folder_bytes(built) == folder_bytes(reference)
    ours, theirs = DatasetIndex.load(built), DatasetIndex.load(reference)
    assert ours.complete and theirs.complete
    assert view(ours) == view(theirs)
    for name in ("list_train.txt", "list_val.txt", "list_test.txt"):
        assert (built / name).read_bytes() == (reference / name).read_bytes()
    for folder in (d for d in built.iterdir() if d.is_dir()):  # the provenance is the build's
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["source"] == json.loads(
            (reference / folder.name / "manifest.json").read_text()
        )["source"] or manifest["source"].startswith("s3://")


# --- the store layer, on memory:// -----------------------------------------------------------


@pytest.mark.unit
def test_secrets_in_urls_are_redacted_wherever_they_are_shown() -> None:
    assert redact("s3://AKIA123:s3cr3t@bucket/raw") == "s3://***@bucket/raw"
    assert redact("see https://h/x?X-Amz-Signature=abc&part=1 now") == (
        "see https://h/x?X-Amz-Signature=***&part=1 now"
    )
    assert (
        redact("gs://bucket/raw?token=t0k&user_key=k3y") == "gs://bucket/raw?token=***&user_key=***"
    )
    assert redact("/plain/path@2x") == "/plain/path@2x"  # no URL: nothing to hide


@pytest.fixture
def memory_root() -> Iterator[str]:
    root = f"memory://collector-test-{random.randrange(1 << 30)}"
    yield root
    fsspec.filesystem("memory").rm(root.removeprefix("memory://"), recursive=True)


@pytest.mark.unit
def test_a_folder_on_memory_is_put_with_its_marker_last_and_resumed_only_when_whole(
    memory_root: str, tmp_path: Path
) -> None:
    store = open_store(f"{memory_root}/ds", flag="-o")
    assert isinstance(store, FsspecStore)
    staged = tmp_path / "walk"
    (staged / "processed").mkdir(parents=True)
    (staged / "info.json").write_text(json.dumps({"recording": "walk"}))
    (staged / "data.hdf5").write_bytes(b"x" * 100)
    (staged / "processed" / "data.csv").write_bytes(b"y" * 10)
    files = {"info.json": len((staged / "info.json").read_text()), "data.hdf5": 100,
             "processed/data.csv": 10}  # fmt: skip
    entry = RecordingEntry(name="walk", path="walk", source="s", status="ok", tool_version="0")
    stamp = BuildStamp(
        recording="walk", folder="walk", fingerprint="f" * 64, segments=["walk"], files=files,
        entry=entry,
    )  # fmt: skip
    (staged / STAMP_NAME).write_text(stamp.model_dump_json())
    order: list[str] = []
    put_file = store.fs.put_file
    store.fs.put_file = lambda lp, rp, **kw: (order.append(Path(rp).name), put_file(lp, rp, **kw))
    store.put_folder(staged, "walk", first=["info.json"], last=STAMP_NAME)
    assert order[0] == "info.json" and order[-1] == STAMP_NAME and len(order) == 4
    assert store.dirs() == ["walk"]
    assert owner(store, "walk") == "walk"
    assert up_to_date(store, "walk", "f" * 64, store.dirs()) is not None
    assert up_to_date(store, "walk", "e" * 64, store.dirs()) is None  # another fingerprint
    store.fs.pipe_file(f"{store.root}/walk/data.hdf5", b"x" * 99)  # damaged: not whole any more
    assert up_to_date(store, "walk", "f" * 64, store.dirs()) is None
    store.remove(f"walk/{STAMP_NAME}")  # killed before the marker: never up to date
    assert up_to_date(store, "walk", "f" * 64, store.dirs()) is None
    remove_stale(store, "walk", keep=[])
    assert store.exists("walk"), "a folder of no known owner was removed"
    store.write_text(f"walk/{STAMP_NAME}", stamp.model_dump_json())
    remove_stale(store, "walk", keep=["walk"])
    assert store.exists("walk")
    remove_stale(store, "walk", keep=[])
    assert not store.exists("walk")


@pytest.mark.unit
def test_dumps_on_memory_are_found_as_on_disk_and_the_dataset_is_not_searched(
    memory_root: str, tmp_path: Path
) -> None:
    simulate(tmp_path / "phone" / "walk", minutes=0.25, seed=71)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "readme.txt").write_text("not a dump\n")
    fs = fsspec.filesystem("memory")
    fs.put(str(tmp_path), f"{memory_root.removeprefix('memory://')}/raw", recursive=True)
    raw = open_store(f"{memory_root}/raw", flag="RAW_ROOT")
    inside = open_store(f"{memory_root}/raw/notes", flag="-o")
    assert find_remote_recordings(raw) == ["phone/walk"]
    assert (
        find_remote_recordings(raw, exclude=open_store(f"{memory_root}/raw/phone", flag="-o")) == []
    )
    assert contains(raw, inside) and not contains(inside, raw)


def test_a_build_on_memory_is_refused_in_one_line(memory_root: str, tmp_path: Path) -> None:
    fsspec.filesystem("memory").mkdir(memory_root.removeprefix("memory://") + "/raw")
    done = subprocess.run(
        collector_cmd("build", f"{memory_root}/raw", "-o", tmp_path / "ds"),
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("collector: error: ") and "memory://" in line
    assert not (tmp_path / "ds").exists()


# --- Dask ------------------------------------------------------------------------------------


def test_a_local_dask_cluster_builds_the_same_dataset(
    walks: Path, local_build: Path, tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    done = subprocess.run(
        collector_cmd("build", walks, "-o", ds, "--scheduler", "local", "--workers", 2, "-q"),
        capture_output=True, text=True, timeout=DEADLINE_S,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert_same_dataset(ds, local_build)
    assert not [p for p in ds.iterdir() if p.name.startswith(".collector-tmp")]
    # the progress follows the cluster: a recording is shown running once a worker runs it
    started = [line.split()[-1] for line in done.stderr.splitlines() if " start " in line]
    assert len(started) >= N_WALKS // 2, done.stderr
    for name in started:
        assert done.stderr.index(f"start   {name}") < done.stderr.index(f" {name}: "), name


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """A scheduler and two single-threaded workers, each started with Dask's CLI in a session
    of its own (so that one can be killed whole: nanny and worker)."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path / "dask-logs"
    logs.mkdir()

    def start(name: str, *args: str) -> subprocess.Popen:
        exe = Path(sys.executable).with_name("dask")
        return subprocess.Popen(
            [str(exe), *args], cwd=tmp_path, start_new_session=True,
            stdout=(logs / f"{name}.out").open("w"), stderr=subprocess.STDOUT,
        )  # fmt: skip

    scheduler = start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--no-dashboard")  # fmt: skip
    workers = [
        start(f"worker{i}", "worker", address, "--nthreads", "1", "--nworkers", "1",
              "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "30")
        for i in range(2)
    ]  # fmt: skip
    client = distributed.Client(address, timeout=60)
    try:
        client.wait_for_workers(2, timeout=60)
    finally:
        client.close()
    try:
        yield address, workers
    finally:
        for proc in [*workers, scheduler]:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


def test_dask_cli_cluster_survives_a_worker_killed_mid_build(
    walks: Path, local_build: Path, tmp_path: Path, dask_cluster
) -> None:
    address, workers = dask_cluster
    ds = tmp_path / "ds"
    build = subprocess.Popen(
        collector_cmd("build", walks, "-o", ds, "--scheduler", address, "-q"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + DEADLINE_S
    while not list(ds.glob(".collector-tmp-build-*")) and time.monotonic() < deadline:
        assert build.poll() is None, build.communicate()
        time.sleep(0.05)
    time.sleep(random.uniform(0.0, 2.0))  # a random instant of a running build
    victim = random.choice(workers)
    os.killpg(victim.pid, signal.SIGKILL)
    _, err = build.communicate(timeout=DEADLINE_S)
    assert build.returncode == 0, err
    index = DatasetIndex.load(ds)
    assert [e.status for e in index.recordings] == ["ok"] * N_WALKS
    assert_same_dataset(ds, local_build)
    assert not [p for p in ds.iterdir() if p.name.startswith(".collector-tmp")]


def test_a_dask_build_whose_client_is_killed_resumes_to_the_same_dataset(
    walks: Path, local_build: Path, tmp_path: Path, dask_cluster
) -> None:
    address, _ = dask_cluster
    ds = tmp_path / "ds"
    cmd = collector_cmd("build", walks, "-o", ds, "--scheduler", address, "-q")
    build = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + DEADLINE_S
    while not list(ds.glob(f"*/{STAMP_NAME}")) and time.monotonic() < deadline:
        assert build.poll() is None, build.communicate()
        time.sleep(0.05)
    os.killpg(build.pid, signal.SIGKILL)
    build.wait()
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=DEADLINE_S)
    assert rerun.returncode == 0, rerun.stderr
    index = DatasetIndex.load(ds)
    assert sorted({e.status for e in index.recordings}) <= ["ok", "skipped"]
    assert "skipped" in {e.status for e in index.recordings}, "nothing was resumed"
    time.sleep(2.0)  # tasks the killed client had started may still be placing their folders
    assert_same_dataset(ds, local_build)


def test_the_scheduler_address_comes_from_dasks_configuration(
    walks: Path, tmp_path: Path, dask_cluster
) -> None:
    address, _ = dask_cluster
    done = subprocess.run(
        collector_cmd("build", walks, "-o", tmp_path / "ds", "--no-validate"),
        capture_output=True, text=True, timeout=DEADLINE_S,
        env={**os.environ, "DASK_SCHEDULER_ADDRESS": address},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    client = distributed.Client(address, timeout=30)
    try:  # the tasks ran on that cluster (its scheduler remembers their keys' prefix)
        prefixes = client.run_on_scheduler(
            lambda dask_scheduler: list(dask_scheduler.task_prefixes)
        )
    finally:
        client.close()
    assert any(p.startswith("collector-build") for p in prefixes), prefixes


def test_an_unreachable_scheduler_is_one_line(walks: Path, tmp_path: Path) -> None:
    done = subprocess.run(
        collector_cmd("build", walks, "-o", tmp_path / "ds",
                      "--scheduler", f"tcp://127.0.0.1:{free_port()}"),
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"},
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert "no Dask scheduler answers" in line


# --- S3 (moto's server) ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def s3_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    pytest.importorskip("s3fs", reason="the cloud extra is not installed")
    exe = Path(sys.executable).with_name("moto_server")
    if not exe.exists():
        pytest.skip("moto's server is not installed (pip install 'moto[server]')")
    port = free_port()
    log = tmp_path_factory.mktemp("moto") / "moto.log"
    server = subprocess.Popen(
        [str(exe), "-H", "127.0.0.1", "-p", str(port)], stdout=log.open("w"),
        stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    env = {
        "FSSPEC_S3_ENDPOINT_URL": f"http://127.0.0.1:{port}",
        "AWS_ACCESS_KEY_ID": "testing-key-id",
        "AWS_SECRET_ACCESS_KEY": "testing-secret-value",
        "AWS_DEFAULT_REGION": "us-east-1",
    }
    deadline = time.monotonic() + 30
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
    try:
        yield {**os.environ, **env}
    finally:
        os.killpg(server.pid, signal.SIGKILL)
        server.wait()


def s3(env: dict[str, str]):  # type: ignore[no-untyped-def]
    import s3fs

    return s3fs.S3FileSystem(
        endpoint_url=env["FSSPEC_S3_ENDPOINT_URL"], key=env["AWS_ACCESS_KEY_ID"],
        secret=env["AWS_SECRET_ACCESS_KEY"], skip_instance_cache=True,
    )  # fmt: skip


def complete_folders(fs, prefix: str) -> dict[str, bool]:  # type: ignore[no-untyped-def]
    """Each folder with a stamp, and whether every file its stamp records is there, whole."""
    out = {}
    fs.invalidate_cache()
    for stamp_path in fs.glob(f"{prefix}/*/{STAMP_NAME}"):
        folder = stamp_path.rsplit("/", 1)[0]
        try:
            stamp = json.loads(fs.cat_file(stamp_path))
            sizes = {
                k.removeprefix(folder + "/"): v["size"]
                for k, v in fs.find(folder, detail=True).items()
            }
        except FileNotFoundError:  # replaced meanwhile
            continue
        out[folder] = all(sizes.get(rel) == size for rel, size in stamp["files"].items())
    return out


def test_s3_in_and_out_builds_the_same_bytes_and_resumes_after_a_kill(
    walks: Path, local_build: Path, tmp_path: Path, s3_env: dict[str, str]
) -> None:
    fs = s3(s3_env)
    bucket = f"collector-{random.randrange(1 << 30)}"
    fs.mkdir(bucket)
    fs.put(str(walks), f"{bucket}/raw", recursive=True)
    cmd = collector_cmd(
        "build", f"s3://{bucket}/raw", "-o", f"s3://{bucket}/ds", "--workers", 2, "-q"
    )
    build = subprocess.Popen(cmd, env=s3_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)  # fmt: skip
    seen_incomplete: list[str] = []
    deadline = time.monotonic() + DEADLINE_S
    while len(complete_folders(fs, f"{bucket}/ds")) < 3 and time.monotonic() < deadline:
        assert build.poll() is None, build.communicate()
        seen_incomplete += [
            f for f, whole in complete_folders(fs, f"{bucket}/ds").items() if not whole
        ]
        time.sleep(0.1)
    os.killpg(build.pid, signal.SIGKILL)  # the client and its workers, mid-way
    build.wait()
    assert not seen_incomplete, f"stamped before complete: {seen_incomplete}"
    rerun = subprocess.run(cmd, env=s3_env, capture_output=True, text=True, timeout=DEADLINE_S)
    assert rerun.returncode == 0, rerun.stderr
    got = tmp_path / "from-s3"
    fs.invalidate_cache()
    fs.get(f"{bucket}/ds", str(got), recursive=True)
    assert_same_dataset(got, local_build)
    index = json.loads((got / "dataset.json").read_text())
    assert index["raw_root"] == f"s3://{bucket}/raw"
    statuses = sorted(e["status"] for e in index["recordings"])
    assert "skipped" in statuses, "the rerun resumed nothing"  # the 3 complete before the kill
    everything = " ".join(p.read_text(errors="replace") for p in got.rglob("*.json"))
    everything += rerun.stdout + rerun.stderr
    assert s3_env["AWS_SECRET_ACCESS_KEY"] not in everything
    assert s3_env["AWS_ACCESS_KEY_ID"] not in everything
    up_to_date_run = subprocess.run(
        cmd, env=s3_env, capture_output=True, text=True, timeout=DEADLINE_S
    )
    assert up_to_date_run.returncode == 0, up_to_date_run.stderr
    index = json.loads(fs.cat_file(f"{bucket}/ds/dataset.json"))
    assert {e["status"] for e in index["recordings"]} == {"skipped"}


def test_s3_refusals_keep_their_meaning(walks: Path, s3_env: dict[str, str]) -> None:
    fs = s3(s3_env)
    bucket = f"collector-{random.randrange(1 << 30)}"
    fs.mkdir(bucket)
    fs.put(str(walks / "walk_0"), f"{bucket}/raw/walk_0", recursive=True)
    fs.pipe_file(f"{bucket}/ds/walk_0/notes.txt", b"someone else's folder\n")

    def build(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(collector_cmd("build", *args, "-q", "--workers", 1), env=s3_env,
                              capture_output=True, text=True, timeout=DEADLINE_S)  # fmt: skip

    inside = build(f"s3://{bucket}/raw", "-o", f"s3://{bucket}/raw/walk_0/out")
    assert inside.returncode == 2 and "inside the raw dump" in inside.stderr, inside.stderr
    same = build(f"s3://{bucket}/raw", "-o", f"s3://{bucket}/raw")
    assert same.returncode == 2 and "RAW_ROOT itself" in same.stderr, same.stderr
    foreign = build(f"s3://{bucket}/raw", "-o", f"s3://{bucket}/ds", "--force")
    assert foreign.returncode == 1
    (entry,) = json.loads(fs.cat_file(f"{bucket}/ds/dataset.json"))["recordings"]
    assert entry["status"] == "failed" and "not a compiled recording" in entry["reason"]
    assert fs.cat_file(f"{bucket}/ds/walk_0/notes.txt") == b"someone else's folder\n"
    missing = build(f"s3://{bucket}/nothing?X-Amz-Signature=sekrit", "-o", f"s3://{bucket}/ds2")
    assert missing.returncode == 2 and "sekrit" not in missing.stderr, missing.stderr


def test_s3_with_a_list_file_and_either_side_local(
    walks: Path, local_build: Path, tmp_path: Path, s3_env: dict[str, str]
) -> None:
    """--list names recordings relative to a remote RAW_ROOT too; a local RAW_ROOT builds into
    s3://, and an s3:// RAW_ROOT into a local folder, with the same bytes."""
    fs = s3(s3_env)
    bucket = f"collector-{random.randrange(1 << 30)}"
    fs.mkdir(bucket)
    fs.put(str(walks / "walk_2"), f"{bucket}/raw/walk_2", recursive=True)
    listed = tmp_path / "list.txt"
    listed.write_text("# one walk\nwalk_2\nwalk_9\n")
    runs = {
        "s3 to local": (f"s3://{bucket}/raw", str(tmp_path / "local-ds")),
        "local to s3": (str(walks), f"s3://{bucket}/ds"),
    }
    for what, (raw, out) in runs.items():
        done = subprocess.run(
            collector_cmd("build", raw, "-o", out, "--list", listed, "--workers", 1, "-q"),
            env=s3_env, capture_output=True, text=True, timeout=DEADLINE_S,
        )  # fmt: skip
        assert done.returncode == 1, (what, done.stderr)  # walk_9 is not there
    fs.invalidate_cache()
    fs.get(f"{bucket}/ds", str(tmp_path / "from-s3"), recursive=True)
    for ds in (tmp_path / "local-ds", tmp_path / "from-s3"):
        index = DatasetIndex.load(ds)
        status = {e.name: (e.status, e.reason) for e in index.recordings}
        assert status["walk_2"][0] == "ok" and status["walk_9"][0] == "failed", status
        assert "not found" in (status["walk_9"][1] or "") or "no such" in (
            status["walk_9"][1] or ""
        )
        assert folder_bytes(ds) == {
            k: v for k, v in folder_bytes(local_build).items() if k.startswith("walk_2/")
        }


def test_a_remote_dump_with_bad_data_fails_with_its_own_reason(
    walks: Path, tmp_path: Path, s3_env: dict[str, str]
) -> None:
    """A worker compiles a private copy of a remote dump: when the data are bad, the reason is
    theirs, not "changed while it was compiled" (the copy is gone by the time it is told)."""
    fs = s3(s3_env)
    bucket = f"collector-{random.randrange(1 << 30)}"
    bad = tmp_path / "raw" / "walk_bad"
    shutil.copytree(walks / "walk_2", bad)
    (bad / "acce.txt").write_text("")
    fs.mkdir(bucket)
    fs.put(str(bad), f"{bucket}/raw/walk_bad", recursive=True)
    done = subprocess.run(
        collector_cmd("build", f"s3://{bucket}/raw", "-o", tmp_path / "ds", "--workers", 1, "-q"),
        env=s3_env, capture_output=True, text=True, timeout=DEADLINE_S,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    (entry,) = DatasetIndex.load(tmp_path / "ds").recordings
    assert entry.status == "failed" and "acce" in (entry.reason or ""), entry.reason
    assert "changed while" not in (entry.reason or ""), entry.reason


def test_an_unreachable_object_store_is_one_line(walks: Path, tmp_path: Path) -> None:
    """No S3 service at the endpoint: one line naming the URL, exit 2, for either side."""
    pytest.importorskip("s3fs", reason="the cloud extra is not installed")
    env = {
        **os.environ,
        "FSSPEC_S3_ENDPOINT_URL": f"http://127.0.0.1:{free_port()}",
        "AWS_ACCESS_KEY_ID": "k",
        "AWS_SECRET_ACCESS_KEY": "s",
        "AWS_MAX_ATTEMPTS": "1",
    }
    for raw, out in (("s3://b/raw", tmp_path / "ds"), (walks, "s3://b/ds")):
        done = subprocess.run(
            collector_cmd("build", raw, "-o", out, "-q"), env=env, capture_output=True,
            text=True, timeout=DEADLINE_S,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        (line,) = done.stderr.strip().splitlines()[-1:]
        assert line.startswith("collector: error: s3://b/") and "cannot be reached" in line
        assert "Traceback" not in done.stderr, done.stderr
