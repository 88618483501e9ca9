"""Robustness curves: Wilson intervals by hand, one figure changed per level, the files."""

import json

import pytest

from quad_sim.core.world.disturbances import load_profile
from quad_train.cli import main
from quad_train.robustness import level_world
from quad_train.robustness import wilson


def test_wilson_intervals_match_the_formula_by_hand():
    # 0 of 50: [0, z² / (n + z²)] = [0, 3.8415 / 53.8415]; 5 of 50: [0.0435, 0.2136].
    assert wilson(0, 50) == pytest.approx((0.0, 3.8414588 / 53.8414588), abs=1e-6)
    assert wilson(5, 50) == pytest.approx((0.04348, 0.21356), abs=1e-4)
    assert wilson(50, 50)[1] == 1.0
    for n in range(1, 201):  # the rate inside its interval, rounding and all
        for k in (0, 1, n - 1, n):
            low, high = wilson(k, n)
            assert low <= k / n <= high
    with pytest.raises(ValueError, match='n must be >= 1'):
        wilson(0, 0)


def test_a_level_changes_one_figure_of_the_base_world():
    base = load_profile('realistic')
    windy = level_world(base, 'wind', 6.0)
    assert windy.wind.mean_speed == (6.0, 6.0)
    assert windy.wind.turbulence == base.wind.turbulence and windy.lidar == base.lidar
    noisy = level_world(base, 'lidar_sigma', 0.1)
    assert noisy.lidar.range_sigma == 0.1 and noisy.wind == base.wind
    with pytest.raises(ValueError, match='axis'):
        level_world(base, 'rain', 1.0)


@pytest.mark.expensive
def test_the_robustness_command_writes_its_table_and_figure(tmp_path, capsys):
    out = tmp_path / 'rob'
    assert main(['robustness', '--controller', 'baseline', '--scenario', '3d', 'vertical',
                 '--episodes', '2', '--winds', '0', '6', '--lidar-sigmas', '--out', str(out),
                 '--quiet']) == 0
    rows = json.loads((out / 'robustness.json').read_text())
    assert [(r['scenario'], r['axis'], r['level']) for r in rows] == [
        ('3d', 'wind', 0.0), ('vertical', 'wind', 0.0), ('3d', 'wind', 6.0),
        ('vertical', 'wind', 6.0)]
    assert all(r['episodes'] == 2 and r['failure_rate_low'] <= r['failure_rate']
               <= r['failure_rate_high'] for r in rows)
    for ext in ('csv', 'md', 'png'):
        assert (out / f'robustness.{ext}').stat().st_size > 0
    assert '| baseline | 3d | wind | 6 m/s | 2 |' in capsys.readouterr().out
    for bad in (['--winds', '-1'], ['--winds', '60'], ['--winds', '--lidar-sigmas']):
        assert main(['robustness', '--controller', 'baseline', *bad, '--out', str(out)]) == 2
