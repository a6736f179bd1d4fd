"""Hardware stand-ins: emulated module firmware, module_sim, and the PyBullet sim of arm, cart and door."""
