"""The names and defaults that define an evolution run, in a module without numpy, so that ``hil``
can list them in its help at once (the modules that use them import them from here)."""

ARCH_NAMES = ("ffnn", "ctrnn", "ctrnn-var")           # controllers.genome
INPUT_MODES = ("rest", "share")                       # network input scaling (controllers.genome)
SENSORS = ("forces", "forces+ankle")                  # what a controller reads (controllers.networks)
INIT_MODES = ("random", "leg-p")                      # initial population (controllers.designed)
DEFAULT_EPISODE_S = 20.0                              # controllers.fitness.EpisodeConfig
DEFAULT_TRAIN_SETS = 4
DEFAULT_HELDOUT_SETS = 20
ENGINES = ("fused", "numpy")                          # evaluation engines (controllers.fitness)
# What an individual is scored on: the paper's ideal plant, or the driven plant (controllers.
# driven: the batched twin of the robot file, the HIL's own firmware, drive, CAN timing and sensors).
PLANTS = ("ideal", "driven")
DEFAULT_ROBOT = "posture_leg"                         # the driven plant's robot file (hil/robots)
DEFAULT_BIPED_EPISODE_S = 2.0                         # the driven biped's episodes (controllers.driven_biped)
