"""Hardware stand-ins: emulated module firmware, module_sim, and the PyBullet arm/cart/door sim."""
