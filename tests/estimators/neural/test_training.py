from momentmatch.estimators.neural.network import layer_widths
from momentmatch.estimators.neural.training import TrainingConfig


def test_a_configuration_knows_its_widths_and_is_hashable():
    config = TrainingConfig(4, 30, 0.5, 1e-4, 1e-3, seed=7)
    assert config.widths(2, 1) == layer_widths(2, 1, 4, 30, 0.5) == [2, 30, 15, 8, 1]
    assert len({config, TrainingConfig(4, 30, 0.5, 1e-4, 1e-3, seed=7)}) == 1
