"""Runtime set-up: nothing changes process state unless configure() is called.

Each check runs in a fresh interpreter, since configure() changes that process for good.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

FIT = """
import numpy as np
import momentmatch as mm
from closed_forms import make_lti
case = make_lti()
data = mm.collect_data(case.system, case.generator, (30.0, 40.0), 80, noise_variance=1e-4, rng=0)
mm.PolynomialMoment(2).fit(data)
mm.NeuralMoment(hyperparameters=dict(L=2, n1=20, rho=0.5, lam=1e-4, eps=1e-2), max_iter=10).fit(data)
"""


def _run(code: str, env_update: dict | None = None) -> dict:
    # Without what configure() set in this process (a study or the command line run by another test).
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MOMENTMATCH_", "XLA_FLAGS", "JAX_"))}
    env.update(env_update or {})
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [os.path.dirname(__file__), env.get("PYTHONPATH")]))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_and_fit_change_no_process_state():
    result = _run(f"""
        import json, os
        import jax
        from threadpoolctl import threadpool_info
        def threads():  # libraries loaded by the fit add pools; the ones there before keep their sizes
            return {{pool["filepath"]: pool["num_threads"] for pool in threadpool_info()}}
        env, cache, pools = dict(os.environ), jax.config.jax_compilation_cache_dir, threads()
        {textwrap.indent(FIT, "        ").strip()}
        print(json.dumps({{"env": dict(os.environ) == env, "cache": jax.config.jax_compilation_cache_dir,
                          "cache_before": cache, "pools": all(threads()[k] == v for k, v in pools.items()),
                          "settings": mm.runtime.settings() is None}}))
    """)
    assert result == {"env": True, "cache": None, "cache_before": None, "pools": True, "settings": True}


def test_configure_applies_flags_threads_and_the_cache(tmp_path):
    cache = tmp_path / "jax-cache"
    result = _run(f"""
        import json, os
        import sys
        import momentmatch as mm
        settings = mm.runtime.configure()
        jax_imported = "jax" in sys.modules
        {textwrap.indent(FIT, "        ").strip()}
        import jax
        print(json.dumps({{"threads": settings.threads, "trainer": mm.runtime.trainer_threads(),
                          "flags": os.environ["XLA_FLAGS"], "cache": jax.config.jax_compilation_cache_dir,
                          "files": len(os.listdir({str(cache)!r})), "jax_imported": jax_imported}}))
    """, {"MOMENTMATCH_THREADS": "3", "MOMENTMATCH_CACHE_DIR": str(cache)})
    assert not result["jax_imported"]  # a study's M1 and M2 workers never import JAX
    assert result["threads"] == result["trainer"] == 3
    assert "--xla_cpu_multi_thread_eigen=false" in result["flags"]
    assert result["cache"] == str(cache) and result["files"] > 0  # the compiled trainer is on disk


@pytest.mark.parametrize(
    "call, env, expected",
    [
        ("configure(jax_cache=False)", {}, None),
        ("configure()", {"MOMENTMATCH_CACHE_DIR": ""}, None),
        ("configure(threads=2, jax_cache='/tmp/mm-cache-test')", {}, "/tmp/mm-cache-test"),
        ("configure()", {"JAX_COMPILATION_CACHE_DIR": "/tmp/a-users-jax-cache"}, "/tmp/a-users-jax-cache"),
    ],
)
@pytest.mark.parametrize("jax_first", [True, False], ids=["jax-imported-first", "jax-imported-after"])
def test_configure_cache_choices(call, env, expected, jax_first):
    result = _run(f"""
        import json, os
        {"import jax" if jax_first else ""}
        import momentmatch as mm
        s = mm.runtime.{call}
        import jax
        print(json.dumps({{"cache": jax.config.jax_compilation_cache_dir, "setting": s.jax_cache}}))
    """, {**env, "JAX_COMPILATION_CACHE_DIR": "/tmp/a-users-jax-cache"} if expected is None else env)
    assert result == {"cache": expected, "setting": expected}


def test_a_users_own_xla_flags_are_kept():
    result = _run("""
        import json, os
        import momentmatch as mm
        mm.runtime.configure(jax_cache=False)
        print(json.dumps({"flags": os.environ["XLA_FLAGS"]}))
    """, {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=true"})
    assert result == {"flags": "--xla_cpu_multi_thread_eigen=true"}


def test_bad_settings_name_the_parameter():
    result = _run("""
        import json
        import momentmatch as mm
        out = {}
        for kwargs in ({"threads": 0}, {"jax_cache": 3}):
            try:
                mm.runtime.configure(**kwargs)
            except mm.ValidationError as exc:
                out[next(iter(kwargs))] = str(exc)
        print(json.dumps(out))
    """)
    assert result["threads"].startswith("threads: expected an integer >= 1")
    assert result["jax_cache"].startswith("jax_cache: expected a folder")
