"""The paper's Tables 1 and 2 (mean and max eval return, mean ± std over its 5 seeds), as data.

Transcribed from the paper's LaTeX source (`table:comparisonMean`, `table:comparisonMax`) by a
script, not by hand; keys are our cell names (`<env>_<algo>`) and variant names (`rl` is the
base algorithm, TRPO or PPO). `experiments.report` sets them beside ours.
"""

from __future__ import annotations

# stat -> cell -> variant -> (mean, std)
PAPER: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "mean": {
        "halfcheetah_ppo": {"rl": (-338.08, 1.62), "lfnd_now": (-160.35, 1.03), "il": (-698.06, 2.25), "lba": (-632.67, 0.74), "pofd": (71.79, 2.78), "lfnd": (203.15, 9.04)},
        "halfcheetah_trpo": {"rl": (67.87, 8.67), "lfnd_now": (558.99, 9.49), "il": (-450.28, 1.05), "lba": (202.35, 8.99), "pofd": (103.57, 9.73), "lfnd": (484.64, 11.13)},
        "hopper_ppo": {"rl": (1709.36, 12.49), "lfnd_now": (1411.17, 8.72), "il": (877.76, 5.04), "lba": (1127.36, 10.48), "pofd": (1436.52, 9.21), "lfnd": (2024.92, 12.71)},
        "hopper_trpo": {"rl": (1491.85, 13.61), "lfnd_now": (1963.89, 17.19), "il": (367.98, 3.52), "lba": (1394.61, 12.49), "pofd": (1301.05, 9.16), "lfnd": (2655.84, 20.91)},
        "humanoid_ppo": {"rl": (436.87, 4.08), "lfnd_now": (477.72, 3.94), "il": (316.46, 2.64), "lba": (372.79, 3.56), "pofd": (384.64, 1.94), "lfnd": (504.4, 4.38)},
        "humanoid_trpo": {"rl": (407.9, 3.98), "lfnd_now": (411.43, 3.42), "il": (184.3, 2.17), "lba": (376.71, 3.81), "pofd": (362.23, 2.12), "lfnd": (443.88, 3.99)},
        "humanoidstandup_ppo": {"rl": (78769.73, 283.49), "lfnd_now": (84537.17, 297.93), "il": (81577.83, 269.12), "lba": (83318.53, 295.48), "pofd": (74862.87, 266.29), "lfnd": (86100.59, 300.45)},
        "humanoidstandup_trpo": {"rl": (78740.67, 320.28), "lfnd_now": (88002.65, 283.67), "il": (80969.97, 271.42), "lba": (87569.64, 405.12), "pofd": (76385.23, 275.43), "lfnd": (92033.78, 373.97)},
        "inverted_pendulum_ppo": {"rl": (881.34, 7.3), "lfnd_now": (633.41, 4.38), "il": (69.63, 0.55), "lba": (491.65, 5.61), "pofd": (866.86, 5.7), "lfnd": (864.85, 7.05)},
        "inverted_pendulum_trpo": {"rl": (888.53, 7.42), "lfnd_now": (769.96, 5.83), "il": (835.53, 6.61), "lba": (852.78, 7.64), "pofd": (917.03, 5.86), "lfnd": (839.16, 6.89)},
        "walker2d_ppo": {"rl": (1753.05, 18.47), "lfnd_now": (1797.58, 9.15), "il": (721.53, 5.01), "lba": (1141.59, 12.09), "pofd": (884.03, 12.13), "lfnd": (2455.43, 18.99)},
        "walker2d_trpo": {"rl": (1153.15, 17.25), "lfnd_now": (2000.67, 14.72), "il": (224.24, 2.63), "lba": (1318.84, 17.31), "pofd": (717.62, 11.93), "lfnd": (2139.25, 20.53)},
    },
    "max": {
        "halfcheetah_ppo": {"rl": (-165.4, 2.71), "lfnd_now": (-72.4, 6.83), "il": (-434.2, 21.25), "lba": (-508.6, 22.31), "pofd": (706.4, 34.08), "lfnd": (865.8, 21.59)},
        "halfcheetah_trpo": {"rl": (755.8, 15.02), "lfnd_now": (794.0, 16.33), "il": (-240.0, 13.65), "lba": (820.2, 16.43), "pofd": (918.8, 19.54), "lfnd": (1017.8, 16.46)},
        "hopper_ppo": {"rl": (2640.2, 66.91), "lfnd_now": (1954.0, 17.08), "il": (1664.8, 126.93), "lba": (1629.4, 26.94), "pofd": (2524.2, 36.01), "lfnd": (2815.2, 47.9)},
        "hopper_trpo": {"rl": (2245.2, 28.31), "lfnd_now": (2556.8, 20.89), "il": (569.2, 12.52), "lba": (2038.0, 38.51), "pofd": (2549.2, 25.99), "lfnd": (3317.2, 28.56)},
        "humanoid_ppo": {"rl": (541.8, 2.99), "lfnd_now": (528.6, 5.39), "il": (351.2, 5.51), "lba": (435.4, 2.42), "pofd": (474.6, 4.17), "lfnd": (571.0, 3.58)},
        "humanoid_trpo": {"rl": (501.2, 2.87), "lfnd_now": (464.6, 4.17), "il": (220.6, 5.91), "lba": (478.6, 2.58), "pofd": (462.8, 3.12), "lfnd": (545.0, 3.43)},
        "humanoidstandup_ppo": {"rl": (87324.2, 243.71), "lfnd_now": (87822.4, 415.35), "il": (84479.2, 373.56), "lba": (88370.8, 440.87), "pofd": (84709.8, 74.62), "lfnd": (89660.2, 262.49)},
        "humanoidstandup_trpo": {"rl": (94034.0, 414.45), "lfnd_now": (94133.6, 647.27), "il": (86425.4, 354.36), "lba": (105440.4, 578.23), "pofd": (94763.2, 1375.2), "lfnd": (101466.4, 486.12)},
        "inverted_pendulum_ppo": {"rl": (994.8, 2.87), "lfnd_now": (876.6, 15.87), "il": (592.6, 56.83), "lba": (774.0, 15.8), "pofd": (999.8, 0.01), "lfnd": (962.2, 6.18)},
        "inverted_pendulum_trpo": {"rl": (981.8, 3.27), "lfnd_now": (933.2, 10.21), "il": (962.4, 4.84), "lba": (981.4, 2.87), "pofd": (1000.0, 0.02), "lfnd": (976.0, 4.12)},
        "walker2d_ppo": {"rl": (2875.6, 54.5), "lfnd_now": (2705.2, 31.56), "il": (1362.4, 153.83), "lba": (1722.6, 25.19), "pofd": (1968.8, 22.83), "lfnd": (3174.4, 38.77)},
        "walker2d_trpo": {"rl": (2614.8, 32.42), "lfnd_now": (2595.2, 22.12), "il": (365.8, 7.24), "lba": (2636.0, 31.29), "pofd": (1943.2, 15.83), "lfnd": (3106.4, 27.44)},
    },
}
