import pytest

from momentmatch import runtime
from momentmatch.study.workers import RuntimeSetup

pytestmark = pytest.mark.slow


def _worker_state():
    from threadpoolctl import threadpool_info

    settings = runtime.settings()
    return settings.threads, settings.blas_threads, {pool["num_threads"] for pool in threadpool_info()}


def test_every_worker_is_set_up_for_one_thread():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.register_plugin(RuntimeSetup())
        (state,) = client.run(_worker_state).values()
        (kept,) = client.run(_heartbeat_noise_kept).values()
    threads, blas, pools = state
    assert (threads, blas) == (1, 1) and pools <= {1}
    assert kept == (False, True)  # the heartbeat's traceback is dropped, other errors are not


def _heartbeat_noise_kept():
    import logging

    logger = logging.getLogger("distributed.worker")

    def passes(message):
        return all(f.filter(logging.LogRecord(logger.name, logging.ERROR, __file__, 0, message, None, None))
                   for f in logger.filters)

    return passes("Failed to communicate with scheduler during heartbeat."), passes("Compute failed for key x")


def _ignores_interrupts():
    import signal

    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


@pytest.mark.parametrize("ignore", [True, False])
def test_a_local_worker_leaves_ctrl_c_to_the_client(ignore):
    import signal

    from distributed import Client, LocalCluster

    # Spawned workers inherit this process's disposition, which a shell's background job starts ignored.
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            client.register_plugin(RuntimeSetup(ignore_interrupts=ignore))
            (ignored,) = client.run(_ignores_interrupts).values()
    finally:
        signal.signal(signal.SIGINT, saved)
    assert ignored is ignore
