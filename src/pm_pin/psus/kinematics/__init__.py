"""The 3-PSU/S closed-form kinematics by concept; put together by
:class:`pm_pin.psus.closed_form.ClosedFormKinematics`.

- :mod:`~pm_pin.psus.kinematics.results`: the results, settings and input checks;
- :mod:`~pm_pin.psus.kinematics.ik`: the inverse kinematics (paper eq. 4-6), batched;
- :mod:`~pm_pin.psus.kinematics.singularity`: Jacobians, type I and type II conditioning;
- :mod:`~pm_pin.psus.kinematics.newton`: Newton's method on SO(3), the numpy reference;
- :mod:`~pm_pin.psus.kinematics.continuation`: FK by certified continuation from a guess;
- :mod:`~pm_pin.psus.kinematics.fk`: the FK front end, batches and trajectories;
- :mod:`~pm_pin.psus.kinematics.fk_all`: every assembly mode (a degree-8 polynomial);
- :mod:`~pm_pin.psus.kinematics.backend`: the compiled kernel or numpy, and LinuxCNC's C.
"""
