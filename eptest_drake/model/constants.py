"""Physical constants used throughout eptest-drake, each with its source.

All values are SI.
"""

#: Newtonian constant of gravitation [m^3 kg^-1 s^-2].
#: Source: CODATA 2018 recommended value (Tiesinga et al., Rev. Mod. Phys. 93, 025010 (2021)),
#: 6.67430(15) x 10^-11 m^3 kg^-1 s^-2.
G = 6.67430e-11

#: Standard acceleration of gravity [m/s^2] used to express accelerations "in g".
#: Source: 3rd CGPM (1901), conventional value g_n = 9.80665 m/s^2 (exact).
STANDARD_GRAVITY = 9.80665

#: Geocentric gravitational constant GM_E [m^3/s^2].  Source: IERS Conventions (2010), Table 1.1 (TT-compatible).
EARTH_GM = 3.986004418e14

#: Earth's equatorial radius [m].  Source: IERS Conventions (2010), Table 1.1 (a_E).
EARTH_RADIUS = 6378136.6

#: Vacuum permittivity epsilon_0 [F/m].  Source: CODATA 2018, 8.8541878128(13) x 10^-12 F/m.
EPSILON_0 = 8.8541878128e-12

#: Boltzmann constant k_B [J/K].  Source: SI (2019 redefinition), 1.380649 x 10^-23 J/K (exact).
BOLTZMANN = 1.380649e-23
