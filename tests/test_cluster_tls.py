"""A cluster closed to strangers (docs/clusters.md#a-cluster-closed-to-strangers): a scheduler started with
TLS (here a LocalCluster of the test's own, as `dask scheduler --tls-...` by hand would be) trains a study
for a client given the CA's and its own certificate (parallel.security) to the numbers of parallel=local;
a client without them, or with another CA's, is refused in one line and exit 2; the SLURM cluster a run
starts serves over TLS, with the user's files or credentials made for the run."""

import datetime
import warnings

import pytest
from distributed import LocalCluster, Security
from omegaconf import OmegaConf
from test_parallel import LOCAL_CLUSTER, TINY, TWO_CELLS, compose_with, same_numbers, train

from countgrid.runs import parallel

pytest.importorskip("cryptography")  # the cluster extra's


def credentials(folder, name: str) -> dict:
    """A certificate authority of its own and one certificate it signed (for every role), as PEM files:
    what `openssl` or a site's CA would hand out."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.timezone.utc)

    def certificate(subject, key, issuer, signer, ca: bool):
        return (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer).public_key(key.public_key())
                .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(days=1))
                .not_valid_after(now + datetime.timedelta(days=1))
                .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
                .sign(signer, hashes.SHA256()))

    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{name} CA")])
    ca = certificate(ca_name, ca_key, ca_name, ca_key, ca=True)
    cert = certificate(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]), key, ca_name, ca_key, ca=False)
    files = {key: folder / f"{name}-{key}.pem" for key in ("ca_file", "cert", "key")}
    files["ca_file"].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    files["cert"].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    files["key"].write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    return {k: str(v) for k, v in files.items()}


@pytest.fixture(scope="module")
def ours(tmp_path_factory):
    return credentials(tmp_path_factory.mktemp("tls"), "ours")


@pytest.fixture(scope="module")
def tls_scheduler(ours):
    """A scheduler and 2 workers that speak TLS only, with certificates our CA signed."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs=parallel.QUIET_HTTP, protocol="tls://",
                      security=parallel.security({"security": ours})) as running:
        assert running.scheduler_address.startswith("tls://")
        yield running.scheduler_address


def refused(app, tmp_path, capsys, *overrides) -> str:
    """The command's one line on its terminal, having exited 2."""
    with pytest.raises(SystemExit) as stop:
        app(*TWO_CELLS, *TINY, f"store={tmp_path / 'store.sqlite'}", f"hydra.run.dir={tmp_path / 'run'}",
            "parallel=dask", "parallel.timeout=5", *overrides)
    assert stop.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    return lines[0]


def test_a_study_on_a_tls_scheduler_gives_the_numbers_of_a_local_run(tls_scheduler, ours, tmp_path):
    spec = {**LOCAL_CLUSTER, "address": tls_scheduler, "security": ours}
    on_tls, tally = train(TWO_CELLS, spec, tmp_path / "store.sqlite")
    assert tally.trained == 4
    same_numbers(on_tls, train(TWO_CELLS)[0])


def test_the_local_cluster_a_run_starts_serves_over_tls_given_the_files(ours):
    """(127.0.0.1 is open to the machine's other users.)"""
    with parallel.connect({**LOCAL_CLUSTER, "security": ours}, 2) as backend:
        assert backend.client.scheduler.address.startswith("tls://")
        assert all(w.startswith("tls://") for w in backend.client.scheduler_info()["workers"])
        assert backend.client.cluster.security.require_encryption


def test_a_client_without_certificates_is_refused_in_one_line(tls_scheduler, app, tmp_path, capsys):
    line = refused(app, tmp_path, capsys, f"parallel.address={tls_scheduler}")
    assert f"parallel.address={tls_scheduler}" in line and "TLS" in line


@pytest.mark.parametrize("whose", ["another CA's certificate", "another CA"])
def test_a_client_with_anothers_credentials_is_refused_in_one_line(whose, ours, tls_scheduler, app, tmp_path,
                                                                   capsys):
    stranger = credentials(tmp_path, "stranger")
    given = {**stranger, "ca_file": ours["ca_file"]} if whose == "another CA's certificate" else stranger
    line = refused(app, tmp_path, capsys, f"parallel.address={tls_scheduler}",
                   *(f"parallel.security.{k}={v}" for k, v in given.items()))
    assert f"parallel.address={tls_scheduler}" in line and "did not accept each other's certificates" in line


def test_certificates_for_a_tcp_address_or_missing_files_are_refused_by_name(ours, app, tmp_path, capsys):
    given = [f"parallel.security.{k}={v}" for k, v in ours.items()]
    line = refused(app, tmp_path, capsys, "parallel.address=tcp://127.0.0.1:8786", *given)
    assert line.startswith("config error: parallel.address") and "tls://" in line
    line = refused(app, tmp_path, capsys, "parallel.address=tls://127.0.0.1:8786", *given[:1],
                   f"parallel.security.cert={tmp_path / 'none.pem'}")
    assert line.startswith("config error: parallel.security.cert") and "no such file" in line


@pytest.mark.parametrize("given", ["the user's files", "none: credentials made for the run"])
def test_the_slurm_cluster_a_run_starts_serves_over_tls(given, ours, tmp_path):
    """Its scheduler listens on tls:// only, and its jobs' workers are started with the certificates (the
    run's temporary ones written, readable by the user only, to parallel.slurm.shared_temp_directory)."""
    overrides = ["parallel=dask", "parallel.cluster=slurm", f"parallel.slurm.shared_temp_directory={tmp_path}"]
    if given == "the user's files":
        overrides += [f"parallel.security.{k}={v}" for k, v in ours.items()]
    spec = OmegaConf.to_container(compose_with(*overrides).parallel, resolve=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nor dask-jobqueue's warning of credentials written to the working folder
        cluster = parallel.slurm_cluster(spec)
    try:
        assert cluster.scheduler_address.startswith("tls://")
        assert cluster.security.require_encryption  # no plain tcp:// connection accepted
        script = cluster.job_script()
        assert "tls://" in script
        for flag in ("--tls-ca-file", "--tls-cert", "--tls-key"):
            path = script.split(flag + " ", 1)[1].split()[0]
            with open(path) as pem:
                assert pem.read().startswith("-----BEGIN")
            if given == "the user's files":
                assert path in ours.values()
            else:
                assert path.startswith(str(tmp_path))
    finally:
        cluster.close()
    assert isinstance(parallel.security(spec, temporary=True), Security)


def test_certificates_under_the_local_backend_or_a_ca_alone_are_refused_by_name(ours, app, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        app(*TWO_CELLS, *TINY, f"hydra.run.dir={tmp_path / 'local'}", f"parallel.security.ca_file={ours['ca_file']}")
    assert stop.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "parallel.security.ca_file" in line and "add parallel=dask" in line
    line = refused(app, tmp_path, capsys, "parallel.address=tls://127.0.0.1:8786",
                   f"parallel.security.ca_file={ours['ca_file']}")
    assert line.startswith("config error: parallel.security.cert") and "TLS needs" in line
