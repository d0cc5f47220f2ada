# baryon_msgs/msg/GalaxyStats: the global state of a baryon run, published on
# /baryon/stats once per publication. Units are in the field names; energies
# are in internal units, 1e10 Msun (km/s)^2.

float64 t_myr               # simulated time [Myr]
uint64 step                 # steps taken since the start
uint64 n_particles          # particles of every species
uint64 n_active             # particles kicked in the last step
float64 dt_min_myr          # shortest time step in use [Myr]
float64 gas_mass_msun       # gas mass [Msun]
float64 star_mass_msun      # mass of all stars, initial and new [Msun]
float64 new_star_mass_msun  # mass of stars formed during the run [Msun]
float64 sfr_msun_per_yr     # star formation rate averaged over 10 Myr [Msun/yr]
float64 h2_fraction         # H2 mass fraction of the gas hydrogen
float64 cold_fraction       # mass fraction of gas below 1000 K
float64 e_kin               # kinetic energy
float64 e_pot               # gravitational potential energy
float64 e_thermal           # thermal energy of the gas
float64 e_tot               # total energy
float64 wall_s              # wall-clock time since the start [s]
string[] parameter_names    # the run-time parameters, e.g. gravity.opening_angle
float64[] parameter_values  # their current values, in the same order
