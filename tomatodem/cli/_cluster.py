"""The runner options a command shares: --cluster local|slurm|pbs, the batch job's size, a
config file, --dry-run, the dashboard."""

import functools
from pathlib import Path

import click

from ..runner.clusters import KINDS, job_script, load_options

_OPTIONS = [
    click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT."),
    click.option("--cluster", type=click.Choice(["local", *KINDS]), default=None,
                 help="local: a Dask LocalCluster of --jobs workers on 127.0.0.1; slurm / pbs: workers started "
                      "as batch jobs (dask-jobqueue)."),
    click.option("--cluster-config", type=click.Path(dir_okay=False, path_type=Path), default=None,
                 help="TOML file with a [cluster] table (queue, account, cores, memory, walltime, jobs, "
                      "interface, python, dashboard); the flags below override it."),
    click.option("--queue", default=None, help="Batch partition (SLURM) or queue (PBS)."),
    click.option("--account", default=None, help="Batch account charged for the jobs."),
    click.option("--cores-per-job", "cores", type=int, default=None,
                 help="Cores of one batch job; it runs one single-threaded worker per core (default 1)."),
    click.option("--memory", default=None, help="Memory of one batch job, e.g. 8GB (default 4GB)."),
    click.option("--walltime", default=None, help="Walltime of one batch job, HH:MM:SS (default 04:00:00)."),
    click.option("--cluster-jobs", "cluster_jobs", type=int, default=None,
                 help="Batch jobs to submit (default 1)."),
    click.option("--interface", default=None,
                 help="Network interface of the scheduler and the workers (default lo: this machine only; "
                      "on a cluster, the one the compute nodes reach this host on, e.g. ib0)."),
    click.option("--dashboard", default=None,
                 help="Serve the Dask dashboard on HOST:PORT, e.g. 127.0.0.1:8787 (default: no dashboard)."),
    click.option("--dry-run", is_flag=True, help="With --cluster slurm|pbs: print the job script and exit."),
]


def cluster_options(command):
    """Add the options; the command receives one ``runner`` dict instead of them."""
    names = ("scheduler", "cluster", "cluster_config", "queue", "account", "cores", "memory", "walltime",
             "cluster_jobs", "interface", "dashboard", "dry_run")

    @functools.wraps(command)
    def wrapper(**kwargs):
        runner = {name: kwargs.pop(name) for name in names}
        return command(runner=runner, **kwargs)

    for option in reversed(_OPTIONS):
        wrapper = option(wrapper)
    return wrapper


def batch_options(runner: dict):
    """The checked batch options, or None when --cluster is not slurm/pbs."""
    if runner["cluster"] not in KINDS:
        return None
    return load_options(runner["cluster_config"], kind=runner["cluster"], queue=runner["queue"],
                        account=runner["account"], cores=runner["cores"], memory=runner["memory"],
                        walltime=runner["walltime"], jobs=runner["cluster_jobs"], interface=runner["interface"],
                        dashboard=runner["dashboard"])


def dry_run(runner: dict) -> bool:
    """Print the job script for --dry-run (True: the command should stop here)."""
    if not runner["dry_run"]:
        return False
    options = batch_options(runner)
    if options is None:
        raise click.UsageError("--dry-run needs --cluster slurm or pbs")
    click.echo(job_script(options), nl=False)
    click.echo(f"# {options.jobs} jobs of {options.cores} worker(s) each would be submitted to {options.kind}.")
    return True
