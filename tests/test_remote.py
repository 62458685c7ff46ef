"""A dataset read from object storage as from a folder (scenegen/store/remote.py): a real
S3-compatible server (moto's, on localhost, with credentials checked), a built dataset
uploaded to it, every sample read back equal to the local read; a flipped byte, a missing
shard, a wrong credential and a server that does not answer each one clear error."""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from scenegen import dataset
from scenegen.errors import DamagedFileError, ScenegenError

pytestmark = pytest.mark.blender
boto3 = pytest.importorskip("boto3", reason="`make test` installs boto3 and moto[server]")
BUCKET = "scenegen-test"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    """moto's S3 server with IAM auth on (its first requests make a user with a key)."""
    pytest.importorskip("moto", reason="`make test` installs moto[server]")
    port = _free_port()
    env = {**os.environ, "INITIAL_NO_AUTH_ACTION_COUNT": "5"}
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-p", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    url = f"http://127.0.0.1:{port}"
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.1)
    setup = {"aws_access_key_id": "setup", "aws_secret_access_key": "setup",
             "endpoint_url": url, "region_name": "us-east-1"}
    iam = boto3.client("iam", **setup)
    iam.create_user(UserName="reader")
    pol = iam.create_policy(PolicyName="all", PolicyDocument=json.dumps({
        "Version": "2012-10-17", "Statement": [{"Effect": "Allow", "Action": "*", "Resource": "*"}]}))
    iam.attach_user_policy(UserName="reader", PolicyArn=pol["Policy"]["Arn"])
    key = iam.create_access_key(UserName="reader")["AccessKey"]
    creds = {"AWS_ACCESS_KEY_ID": key["AccessKeyId"], "AWS_SECRET_ACCESS_KEY": key["SecretAccessKey"],
             "AWS_ENDPOINT_URL": url, "AWS_DEFAULT_REGION": "us-east-1"}
    s3 = boto3.client("s3", aws_access_key_id=creds["AWS_ACCESS_KEY_ID"],
                      aws_secret_access_key=creds["AWS_SECRET_ACCESS_KEY"], endpoint_url=url,
                      region_name="us-east-1")
    s3.create_bucket(Bucket=BUCKET)
    yield s3, creds
    proc.terminate()
    proc.wait(timeout=30)


def _upload(s3, folder: Path, prefix: str) -> None:
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.name.endswith(".lock"):
            s3.upload_file(str(p), BUCKET, f"{prefix}/{p.relative_to(folder).as_posix()}")


@pytest.fixture
def aws(server, monkeypatch):
    """The standard AWS variables set to the server's user, as a trainer sets them."""
    s3, creds = server
    for k, v in creds.items():
        monkeypatch.setenv(k, v)
    return s3


def test_a_dataset_in_a_bucket_reads_as_the_folder_it_was_built_in(tiny_build, aws, tmp_path,
                                                                    monkeypatch):
    _, out, *_ = tiny_build
    _upload(aws, out, "ds")
    local = dataset.open(out)
    remote = dataset.open(f"s3://{BUCKET}/ds", cache=tmp_path / "mirror")
    assert len(remote) == len(local) > 0 and remote.url == f"s3://{BUCKET}/ds"
    assert not list((tmp_path / "mirror").rglob("crops/*.parquet"))  # footers read in place
    for i in range(len(local)):
        a, b = local[i], remote[i]
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k
    ba, bb = local.batch(range(len(local))), remote.batch(range(len(local)))
    assert all(np.array_equal(np.asarray(ba[k]), np.asarray(bb[k])) for k in ba)
    mid = sorted(local.models)[0]
    assert np.array_equal(remote.depth_views(mid, 80), local.depth_views(mid, 80))
    assert np.array_equal(remote.views(168)["quat_m2c"], local.views(168)["quat_m2c"])
    # the mirror is kept: a second open (another process) fetches nothing again but the
    # manifest (read afresh each open: it says what the store holds now)
    from scenegen.store import remote as store_remote

    fetched, read_bytes = [], store_remote.Remote.read_bytes
    monkeypatch.setattr(store_remote.Remote, "read_bytes",
                        lambda self, rel: fetched.append(rel) or read_bytes(self, rel))
    again = dataset.open(f"s3://{BUCKET}/ds", cache=tmp_path / "mirror")
    got = again[0]
    assert np.array_equal(got["rgb"], local[0]["rgb"])
    assert np.array_equal(again.depth_views(mid, 80), local.depth_views(mid, 80))
    assert [r for r in fetched if r != "manifest.json"] == [], fetched
    first_fetches = []
    monkeypatch.setattr(store_remote.Remote, "read_bytes",  # the check can fail: a new mirror
                        lambda self, rel: first_fetches.append(rel) or read_bytes(self, rel))
    dataset.open(f"s3://{BUCKET}/ds", cache=tmp_path / "mirror2").depth_views(mid, 80)
    assert [r for r in first_fetches if r != "manifest.json"], first_fetches


def test_a_flipped_byte_a_missing_shard_and_a_wrong_key_are_each_one_clear_error(
        tiny_build, aws, tmp_path, monkeypatch):
    _, out, *_ = tiny_build
    _upload(aws, out, "bad")
    shard = "crops/shard-00000.parquet"
    data = bytearray((out / shard).read_bytes())
    data[len(data) // 3] ^= 0x01
    aws.put_object(Bucket=BUCKET, Key=f"bad/{shard}", Body=bytes(data))
    ds = dataset.open(f"s3://{BUCKET}/bad", cache=tmp_path / "m1")
    with pytest.raises(DamagedFileError, match=f"s3://{BUCKET}/bad/{shard}: its bytes are not"):
        ds.batch(range(len(ds)))
    assert not list((tmp_path / "m1").rglob("shard-00000.parquet"))  # nothing of it kept
    aws.delete_object(Bucket=BUCKET, Key=f"bad/{shard}")
    with pytest.raises(DamagedFileError, match=f"s3://{BUCKET}/bad/{shard}: missing"):
        dataset.open(f"s3://{BUCKET}/bad", cache=tmp_path / "m2")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "not-the-key")
    with pytest.raises(ScenegenError, match="access refused.*AWS_SECRET_ACCESS_KEY"):
        dataset.open(f"s3://{BUCKET}/bad", cache=tmp_path / "m3")


def test_a_server_that_does_not_answer_is_retried_then_named(monkeypatch, tmp_path):
    from scenegen.store import remote

    monkeypatch.setattr(remote, "BACKOFF_S", 0.01)
    monkeypatch.setenv("AWS_ENDPOINT_URL", f"http://127.0.0.1:{_free_port()}")  # nobody there
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "x")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "y")
    monkeypatch.setenv("AWS_EC2_METADATA_DISABLED", "true")
    t0 = time.perf_counter()
    with pytest.raises(remote.RemoteReadError, match=f"s3://{BUCKET}/nowhere/.*: could not be "
                                                     f"read after {remote.RETRIES} tries"):
        dataset.open(f"s3://{BUCKET}/nowhere", cache=tmp_path / "m")
    assert time.perf_counter() - t0 < 60


def test_a_mirror_copy_damaged_on_this_disk_is_removed_and_fetched_again(
        tiny_build, aws, tmp_path):
    """A byte of the mirror's copy of a shard flipped in place after it was fetched and
    verified (its size and mtime put back, so the mirror still trusts it): the page's CRC
    fails, the error names the mirror's copy and says it is removed and fetched afresh on
    the next read, which then returns the store's bytes (before: it advised `status` or a
    rebuild of a dataset that was fine)."""
    import os

    _, out, *_ = tiny_build
    _upload(aws, out, "crc")
    mirror = tmp_path / "mirror"
    ds = dataset.open(f"s3://{BUCKET}/crc", cache=mirror)
    want = ds.batch(range(len(ds)))
    copy, = mirror.rglob("crops/shard-00000.parquet")
    st = copy.stat()
    with open(copy, "r+b") as f:
        f.seek(st.st_size // 3)
        b = f.read(1)
        f.seek(st.st_size // 3)
        f.write(bytes([b[0] ^ 0x01]))
    os.utime(copy, ns=(st.st_atime_ns, st.st_mtime_ns))
    again = dataset.open(f"s3://{BUCKET}/crc", cache=mirror)
    with pytest.raises(DamagedFileError, match="the mirror's copy of .* is removed from the "
                                               "mirror: read again"):
        again.batch(range(len(again)))
    assert not copy.exists()
    got = dataset.open(f"s3://{BUCKET}/crc", cache=mirror).batch(range(len(again)))
    assert all(np.array_equal(np.asarray(want[k]), np.asarray(got[k])) for k in want)


@pytest.mark.parametrize("exc, refused", [
    (PermissionError("denied"), True),
    (OSError("When reading information for key 'ds/b403.txt' in bucket 'b': AWS Error "
             "NETWORK_CONNECTION during HeadObject operation: curlCode: 7"), False),
    (OSError("AWS Error ACCESS_DENIED during GetObject operation: Access Denied"), True),
    (OSError("AWS Error [code 15] during HeadObject operation: 403 bytes"), False),
    (OSError("HTTP status code 403 for https://x/ds/manifest.json"), True),
    (OSError("read 4030 bytes of crops/shard-00403.parquet"), False),
    (OSError("Status(PERMISSION_DENIED: caller lacks storage.objects.get)"), True),
])
def test_an_access_refusal_is_told_by_the_errors_status_never_a_number_in_its_text(
        exc, refused):
    from scenegen.store import remote

    assert remote._refused(exc) is refused
