import momentmatch as mm


def test_every_error_derives_from_one_base_and_bad_input_is_a_value_error():
    for cls in (mm.ValidationError, mm.NotFittedError, mm.SimulationError, mm.DivergenceError):
        assert issubclass(cls, mm.MomentMatchError)
    assert issubclass(mm.ValidationError, ValueError) and issubclass(mm.NotFittedError, mm.ValidationError)
    assert issubclass(mm.DivergenceError, mm.SimulationError) and issubclass(mm.SimulationError, RuntimeError)
    assert mm.SimulationError("stopped", t_reached=2.5).t_reached == 2.5
    assert issubclass(mm.GridBoundaryWarning, UserWarning)
