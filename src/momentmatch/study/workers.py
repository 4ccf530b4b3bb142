"""What every Dask worker of a study runs when it starts: the runtime set-up."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from .. import runtime


class RuntimeSetup(WorkerPlugin):
    """Calls :func:`momentmatch.runtime.configure` with one trainer and one BLAS thread.

    Registered with the client, so that workers a nanny restarts, and those of a
    remote cluster, are set up the same way as the LocalCluster's.
    """

    name = "momentmatch-runtime"

    def setup(self, worker) -> None:
        runtime.configure(threads=1, blas_threads=1)
