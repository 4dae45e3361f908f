"""The names the collision model is written in: Cassie's two legs and the six link pairs.

The collision model predicts, and the simulator (:mod:`stlc.sim.cassie`) measures, one signed
distance per pair, in this order.
"""

#: The two legs, as the MuJoCo model prefixes their bodies; the stance leg of the collision
#: model's evaluators.
SIDES = ("left", "right")

#: The six collision pairs of the paper (Sec. IV-B): left link letter, right link letter
#: (S shin, T tarsus, A achilles rod).
PAIRS = ("LSRS", "LSRT", "LSRA", "LTRS", "LTRT", "LARS")
