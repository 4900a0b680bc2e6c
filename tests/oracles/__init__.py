"""The tests' oracles: slow, obvious versions of the compiled or vectorized code in
``hullmocap``, one module per topic. The tests compare the fast code against them to the bit
(or to the stated tolerance). Nothing in ``hullmocap`` imports them."""
