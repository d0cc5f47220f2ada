# baryon_msgs/msg/BranchComparison: the variants of a branched run side by
# side, published on /baryon/comparison and recorded once per
# branch.compare_every_myr of simulated time: one row per variant, the i-th
# entry of every array. Each row is the variant's state at its first step at
# or after t_myr.

std_msgs/Header header
float64 t_myr               # the time the rows are taken at [Myr]
string[] variant            # the variants' names, base first
float64[] sfr_msun_per_yr   # star formation rate averaged over 10 Myr [Msun/yr]
float64[] gas_mass_msun     # gas mass [Msun]
float64[] h2_fraction       # H2 mass fraction of the gas hydrogen
float64[] cold_fraction     # mass fraction of gas below 1000 K
