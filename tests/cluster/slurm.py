"""A one-node SLURM cluster with accounting, stood up from Debian's packages for a test and stopped by its pids.

Debian's ``slurm-wlm`` (slurmctld, slurmd), ``slurmdbd``, ``mariadb-server`` and ``munge`` (see
:data:`DEBIAN_PACKAGES`; ``.ci/run`` installs them), no systemd and no cgroup plugins: every daemon runs in the
foreground as a child of this process, with its configuration, state, sockets and logs in one temporary
directory, on ports of 127.0.0.1 free at the start. The clients (``sbatch``, ``sacct``, ``scancel``) find the
cluster through ``SLURM_CONF``, which :meth:`OneNodeSlurm.env` sets, and through Debian's
``/etc/slurm/slurm.conf``, a link to it while the cluster runs: the SLURM plugin's job step starts ``srun`` with
the ``SLURM_*`` variables removed, as on a real cluster, where the configuration is in that place. A machine that
already has that file is refused; a munged already running is used.
"""

from __future__ import annotations

import getpass
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

#: The Debian packages of the cluster.
DEBIAN_PACKAGES = ("slurm-wlm", "slurmdbd", "mariadb-server", "munge")
#: The programs they give that the cluster starts or calls.
PROGRAMS = ("munged", "mungekey", "mariadb-install-db", "mariadbd", "slurmdbd", "slurmctld", "slurmd", "sacctmgr")
CLUSTER, ACCOUNT, PARTITION = "tropobound", "tropobound", "debug"
#: Where SLURM's commands look for the configuration when ``SLURM_CONF`` is not set (Debian's build).
SYSTEM_CONF = Path("/etc/slurm/slurm.conf")


def missing_programs() -> list[str]:
    """The cluster's programs not on this machine (none once :data:`DEBIAN_PACKAGES` are installed)."""
    sbin = os.pathsep.join((os.environ.get("PATH", ""), "/usr/sbin", "/sbin"))
    return [p for p in PROGRAMS if shutil.which(p, path=sbin) is None]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(predicate, what: str, timeout: float = 60.0, proc: subprocess.Popen | None = None, log: Path | None = None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{what}: the daemon exited ({proc.returncode}): {_tail(log)}")
        if predicate():
            return
        time.sleep(0.25)
    raise RuntimeError(f"{what}: not ready after {timeout:.0f} s: {_tail(log)}")


def _tail(log: Path | None) -> str:
    return log.read_text(errors="replace")[-2000:] if log is not None and log.exists() else ""


class OneNodeSlurm:
    """slurmctld, slurmd and slurmdbd on this host, with munge and a MariaDB for the accounts.

    Use as a context manager; on exit every daemon it started is stopped by its pid (SIGTERM, then SIGKILL).
    The node has this host's cores and ``mem_mb`` of memory; the account :data:`ACCOUNT` holds the user.
    """

    def __init__(self, root: Path, mem_mb: int = 8000, min_job_age_s: int = 300):
        self.root = Path(root)
        self.mem_mb, self.min_job_age_s = mem_mb, min_job_age_s
        self.host = socket.gethostname().split(".")[0]
        self.procs: dict[str, subprocess.Popen] = {}
        self.ports = {k: _free_port() for k in ("mysql", "dbd", "ctld", "slurmd")}
        self.linked = False

    # -- the clients' view
    def env(self) -> dict[str, str]:
        """This process's environment with ``SLURM_CONF`` at the cluster (and the sbin tools on ``PATH``)."""
        path = os.pathsep.join((os.environ.get("PATH", ""), "/usr/sbin", "/sbin"))
        return os.environ | {"SLURM_CONF": str(self.root / "slurm.conf"), "PATH": path}

    def run(self, *args: str, check: bool = True) -> str:
        """A SLURM client command on the cluster; its standard output."""
        res = subprocess.run(args, env=self.env(), capture_output=True, text=True, timeout=60)
        if check and res.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed ({res.returncode}): {res.stderr}")
        return res.stdout

    # -- start and stop
    def __enter__(self) -> OneNodeSlurm:
        try:
            self._start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _start(self) -> None:
        for d in ("state", "spool", "db", "log"):
            (self.root / d).mkdir(parents=True, exist_ok=True)
        os.chmod(self.root, 0o755)  # munged refuses a socket directory others may write; this one is the user's
        self._munge()
        self._mariadb()
        self._write_slurm_conf()
        self._slurmdbd()
        for cmd in (
            ("sacctmgr", "-i", "add", "cluster", CLUSTER),
            ("sacctmgr", "-i", "add", "account", ACCOUNT, "Description=tests", "Organization=tropobound"),
            ("sacctmgr", "-i", "add", "user", getpass.getuser(), f"Account={ACCOUNT}"),
        ):
            self.run(*cmd)
        self._daemon("slurmctld", ["slurmctld", "-D", "-f", str(self.root / "slurm.conf")])
        _wait(
            lambda: self.run("scontrol", "ping", check=False).count("UP") > 0,
            "slurmctld",
            proc=self.procs["slurmctld"],
            log=self.root / "log/slurmctld.log",
        )
        self._daemon("slurmd", ["slurmd", "-D", "-f", str(self.root / "slurm.conf")])
        _wait(self._node_idle, "slurmd", proc=self.procs["slurmd"], log=self.root / "log/slurmd.log")

    def _node_idle(self) -> bool:
        return self.run("sinfo", "-h", "-N", "-o", "%t", check=False).strip() == "idle"

    def _daemon(self, name: str, cmd: list[str]) -> subprocess.Popen:
        out = open(self.root / "log" / f"{name}.out", "wb")  # noqa: SIM115 (closed with the daemon's log)
        proc = subprocess.Popen(cmd, env=self.env(), stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs[name] = proc
        return proc

    def _munge(self) -> None:
        key = self.root / "munge.key"
        subprocess.run(["mungekey", "--create", f"--keyfile={key}"], check=True, env=self.env())
        key.chmod(0o600)
        # the clients (sacctmgr, sbatch) ask munge on its default socket, whatever AuthInfo says; a munged
        # already there (started by the package's install) serves this cluster as well: every party asks the same one
        self.munge_socket = Path("/run/munge/munge.socket.2")
        if self.munge_socket.exists():
            if subprocess.run(["munge", "-n"], capture_output=True).returncode == 0:
                return
            raise RuntimeError(f"{self.munge_socket} exists but no munged answers on it: remove it, or start munged")
        self.munge_socket.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
        self._daemon(
            "munged",
            [
                "munged", "--foreground", "--force", f"--socket={self.munge_socket}", f"--key-file={key}",
                f"--pid-file={self.root / 'munged.pid'}", f"--log-file={self.root / 'log/munged.log'}",
                f"--seed-file={self.root / 'munged.seed'}",
            ],
        )  # fmt: skip
        _wait(self.munge_socket.exists, "munged", proc=self.procs["munged"], log=self.root / "log/munged.log")

    def _mariadb(self) -> None:
        db, sock = self.root / "db", self.root / "mysqld.sock"
        subprocess.run(
            ["mariadb-install-db", "--no-defaults", f"--datadir={db}", "--user=root", "--skip-test-db",
             "--auth-root-authentication-method=normal"],
            check=True, capture_output=True, env=self.env(),
        )  # fmt: skip
        self._daemon(
            "mariadbd",
            ["mariadbd", "--no-defaults", f"--datadir={db}", f"--socket={sock}", f"--port={self.ports['mysql']}",
             "--bind-address=127.0.0.1", f"--pid-file={self.root / 'mysqld.pid'}", "--user=root",
             "--innodb-buffer-pool-size=64M", f"--log-error={self.root / 'log/mariadb.log'}"],
        )  # fmt: skip

        def sql(statement: str) -> bool:
            cmd = ["mariadb", "--no-defaults", f"--socket={sock}", "-uroot", "-e", statement]
            return subprocess.run(cmd, capture_output=True).returncode == 0

        _wait(lambda: sql("SELECT 1"), "mariadbd", proc=self.procs["mariadbd"], log=self.root / "log/mariadb.log")
        ok = sql(
            "CREATE USER 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm'; "
            "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; FLUSH PRIVILEGES;"
        )
        if not ok:
            raise RuntimeError("mariadb: could not create the accounting user")

    def _write_slurm_conf(self) -> None:
        r, user, p = self.root, getpass.getuser(), self.ports
        auth = "AuthType=auth/munge\n"
        (r / "slurmdbd.conf").write_text(
            f"{auth}DbdHost={self.host}\nDbdAddr=127.0.0.1\nDbdPort={p['dbd']}\nSlurmUser={user}\n"
            f"LogFile={r / 'log/slurmdbd.log'}\nPidFile={r / 'slurmdbd.pid'}\n"
            "StorageType=accounting_storage/mysql\nStorageHost=127.0.0.1\n"
            f"StoragePort={p['mysql']}\nStorageUser=slurm\nStoragePass=slurm\nStorageLoc=slurm_acct_db\n"
        )
        (r / "slurmdbd.conf").chmod(0o600)
        cpus = os.cpu_count() or 1
        (r / "slurm.conf").write_text(
            f"ClusterName={CLUSTER}\nSlurmctldHost={self.host}(127.0.0.1)\n{auth}"
            f"SlurmUser={user}\nSlurmdUser={user}\nSlurmctldPort={p['ctld']}\nSlurmdPort={p['slurmd']}\n"
            f"StateSaveLocation={r / 'state'}\nSlurmdSpoolDir={r / 'spool'}\n"
            f"SlurmctldPidFile={r / 'slurmctld.pid'}\nSlurmdPidFile={r / 'slurmd.pid'}\n"
            f"SlurmctldLogFile={r / 'log/slurmctld.log'}\nSlurmdLogFile={r / 'log/slurmd.log'}\n"
            "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/linux\n"
            "SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU_Memory\nSchedulerType=sched/backfill\n"
            "MpiDefault=none\nReturnToService=2\nSwitchType=switch/none\nLaunchParameters=use_interactive_step\n"
            f"AccountingStorageType=accounting_storage/slurmdbd\nAccountingStorageHost={self.host}\n"
            f"AccountingStoragePort={p['dbd']}\nAccountingStoreFlags=job_comment\nJobCompType=jobcomp/none\nMinJobAge={self.min_job_age_s}\n"
            f"NodeName={self.host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={self.mem_mb} State=UNKNOWN\n"
            f"PartitionName={PARTITION} Nodes={self.host} Default=YES MaxTime=INFINITE State=UP\n"
        )
        if SYSTEM_CONF.exists() or SYSTEM_CONF.is_symlink():
            raise RuntimeError(f"{SYSTEM_CONF} exists: this machine has a SLURM of its own; the test starts its own")
        SYSTEM_CONF.parent.mkdir(parents=True, exist_ok=True)
        SYSTEM_CONF.symlink_to(r / "slurm.conf")
        self.linked = True

    def _slurmdbd(self) -> None:
        self._daemon("slurmdbd", ["slurmdbd", "-D"])
        proc = self.procs["slurmdbd"]
        # slurmdbd reads slurmdbd.conf beside SLURM_CONF; it is up when sacctmgr can ask it
        ask = ["sacctmgr", "-n", "list", "cluster"]
        up = lambda: subprocess.run(ask, env=self.env(), capture_output=True).returncode == 0  # noqa: E731
        _wait(up, "slurmdbd", proc=proc, log=self.root / "log/slurmdbd.log")

    def stop(self) -> None:
        """Stop every daemon this cluster started, by its pid (SIGTERM, then SIGKILL after 20 s), and remove the
        link it made at :data:`SYSTEM_CONF`."""
        for name in ("slurmd", "slurmctld", "slurmdbd", "mariadbd", "munged"):
            proc = self.procs.pop(name, None)
            if proc is None or proc.poll() is not None:
                continue
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if self.linked:
            SYSTEM_CONF.unlink(missing_ok=True)
            self.linked = False
