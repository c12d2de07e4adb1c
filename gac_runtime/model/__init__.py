"""Layer 2: robot descriptions, the protocol-neutral robot state, pinocchio kinematics, the LR Mate files."""
