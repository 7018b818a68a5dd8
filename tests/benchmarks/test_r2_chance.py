"""benchmarks/r2_chance.py: a fit to noise scores at least 0 in sample (w = 0 with b = ȳ is one
of the fits it searches over, and scores exactly 0) and less held out; more critics fit more."""


from tests.benchmarks import script

r2_chance = script("r2_chance")


def test_chance_in_sample_is_positive_held_out_below_it_and_grows_with_the_critics():
    inside, held = r2_chance.chance(21, 5, 40, "stacked", True, seed=0)
    assert 0 < inside < 0.5 and held < 0 < inside
    more, _ = r2_chance.chance(21, 15, 40, "stacked", True, seed=0)
    assert more > inside
    assert r2_chance.chance(21, 5, 40, "stacked", True, seed=0) == (inside, held)  # seeded
