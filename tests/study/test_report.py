"""The report: its summary table, and index.html opened in headless Chromium (every image must load)."""

import pytest

from momentmatch.cli import main
from momentmatch.pages import NO_CHROMIUM, chromium, images_loaded, rendered_dom
from momentmatch.study.records import TaskRecord
from momentmatch.study.summary import summarize


@pytest.mark.skipif(chromium() is None, reason=NO_CHROMIUM)
def test_index_html_images_load_in_chromium(tmp_path):
    (tmp_path / "study.toml").write_text('runs = 2\nbenchmarks = ["user_benchmark:lti"]\n[methods.m1]\ndegree = 2\n')
    out = tmp_path / "out"
    assert main(["reproduce", "--config", str(tmp_path / "study.toml"), "--out", str(out), "--workers", "1"]) == 0
    page = out / "report" / "index.html"
    dom = rendered_dom(page, tmp_path / "profile")
    assert images_loaded(dom) == (2, 2), dom[:2000]
    assert "Fit index (17)" in dom


def test_summary_counts():
    rows = [TaskRecord("b", "m1", k, k, "done" if k < 2 else "failed", 0.5 + k / 10 if k < 2 else None, k == 0,
                       error="" if k < 2 else "boom") for k in range(3)]
    (s,) = summarize(rows, ["b"], ["m1"])
    assert (s.median, s.minimum, s.maximum, s.done, s.failed, s.attractive) == (0.55, 0.5, 0.6, 2, 1, 1)


def test_the_share_outside_the_data_is_a_median_and_shown(tmp_path):
    from momentmatch.study.report import fit_table_markdown

    rows = [TaskRecord("b", "m1", k, k, "done", 0.9, True, outside_share=share) for k, share in enumerate((1.0, 0.9, 0.2))]
    rows.append(TaskRecord("b", "m1", 3, 3, "failed", None, None, error="boom"))
    (s,) = summarize(rows, ["b"], ["m1"])
    assert s.outside == 0.9
    assert fit_table_markdown([s]).splitlines()[-1].endswith("| 90% |")


def test_a_neural_method_is_labelled_with_its_tuner():
    rows = [TaskRecord("b", m, 0, 0, "done", 0.9, True, tuner=t) for m, t in (("m1", ""), ("m3", "fast"), ("m4", "glisr"))]
    labels = [s.label for s in summarize(rows, ["b"], ["m1", "m3", "m4"])]
    assert labels == ["M1", "M3 (fast)", "M4 (glisr)"]


def _rows(benchmark="b"):
    return [TaskRecord(benchmark, m, k, k, "done", 0.9 + k / 100, True) for m in ("m1", "m2") for k in range(3)]


def test_the_box_plot_title_fits_above_a_single_benchmark_and_fit_stops_at_1():
    from momentmatch.study.figures import boxplot_figure

    fig = boxplot_figure(_rows(), ["b"], ["m1", "m2"])
    fig.canvas.draw()
    title = fig._suptitle.get_window_extent()
    assert 0 <= title.x0 and title.x1 <= fig.bbox.width
    assert fig.axes[0].get_ylim()[1] == 1.0


def test_a_study_without_description_has_no_dangling_dash():
    from momentmatch.study.report import _study_line

    assert _study_line({"description": "", "runs": 3, "seed": 0}) == "3 runs, seed 0"
    assert _study_line({"description": "mine", "runs": 3, "seed": 0}) == "mine &mdash; 3 runs, seed 0"


def test_a_module_attribute_benchmark_is_labelled_by_its_name():
    from momentmatch.study.figures import boxplot_figure
    from momentmatch.study.summary import benchmark_label

    assert benchmark_label("user_benchmark:lti") == "lti"
    assert benchmark_label("nowhere_module:thing") == "nowhere_module:thing"  # unresolvable: shown as stored
    fig = boxplot_figure(_rows("user_benchmark:lti"), ["user_benchmark:lti"], ["m1", "m2"])
    assert fig.axes[0].get_title() == "lti"
