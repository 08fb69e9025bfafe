# countgrid's root config. Every key here is a documented default (docs/reference/config.md, generated from these comments).
# A run without +study trains one cell: the selected condition with model.hidden and model.lr.
# (`python -m countgrid.tune` adds its search space, conf/tune.yaml; `python -m countgrid.robot` has
# its own root, conf/robot_gestures.yaml.)
defaults:
  - countgrid_schema         # the typed schema (countgrid/config/schema.py): unknown keys and wrong types are refused
  - condition: c1
  - gesture_pad: stay
  - visual: ideal            # visual=camera: the map from the iCub's eye camera (conf/visual/camera.yaml)
  - parallel: local          # parallel=dask: train on a dask.distributed cluster (conf/parallel/, docs/clusters.md)
  - optional hparams: null   # hparams=tuned | tuned_shared: what `python -m countgrid.tune` found (sweeps/hparams/)
  - _self_
  # reading=spec | inferred: how the paper's open questions (docs/model.md#open-questions-and-readings) are answered; after _self_
  # so that a reading's keys replace the defaults below (command-line overrides still win)
  - reading: spec
  # debug=smoke: a run of seconds (conf/debug/smoke.yaml), to check a config or the install
  - debug: null

seed: 0               # master seed: repetition k draws everything from (seed, k, what trains its network),
                      # never from the cell's name: cells trained alike train the same networks
repetitions: 15       # independent trainings per cell
test_sets: 50         # test sub-epochs per repetition (their own seeded stream)
n_jobs: ${countgrid_cpus:}   # worker processes, one torch thread each; default: the cores this process may use
                             # (its CPU affinity, e.g. 16 on a 16-core machine), or inside a SLURM job its
                             # allocation, $SLURM_CPUS_PER_TASK; run.json records the value used. Under
                             # parallel=dask the LocalCluster's workers, or with a scheduler or cluster of
                             # one's own the workers the populations are planned for
store: outputs/store.sqlite   # results store (relative to where you run): every trained network and its
                              # scores; a later run trains only what it lacks and scores again only what
                              # a changed scoring setting needs; null = keep nothing
store_on_damage: retrain   # a stored network whose record is damaged (it does not load, or its content hash does
                           # not match): retrain = say so in one line and train it again | fail = stop, naming
                           # the store and the record (`python -m countgrid.store verify STORE` lists them all)
keep_weights: false   # also write every repetition's trained network to networks.npz in the run directory,
                      # for `python -m countgrid.inspect` (the store keeps them in any case)

# Where the populations train; the backend is the group: parallel=local (joblib, the default) | dask. The keys
# below are parallel=dask's (docs/clusters.md); under parallel=local they stay null. No setting here changes a number.
parallel:
  address: null       # a running dask scheduler, e.g. tcp://10.0.0.5:8786 (`dask scheduler`; workers: `dask worker
                      # ADDRESS`); null = start a cluster: a LocalCluster of n_jobs single-threaded worker
                      # processes, or parallel.cluster's
  cluster: null       # slurm = workers as SLURM jobs through dask-jobqueue (parallel.slurm); null = a LocalCluster
  timeout: 30         # seconds to wait for the scheduler to answer before giving up
  retries: 2          # times a task that raised is run again; a task whose worker died is rerun anyway (up to
                      # dask's distributed.scheduler.allowed-failures, 3)
  security:           # TLS for a tls:// scheduler (docs/clusters.md#a-cluster-closed-to-strangers): PEM files, as
                      # distributed's Security takes them; null = none here (dask's own config may give them)
    ca_file: null     # the certificate authority's certificate, which signed the scheduler's, the workers' and this one
    cert: null        # this client's certificate; a cluster this run starts (LocalCluster, SLURM) serves with it too
    key: null         # its private key; null = in the cert file
  slurm:              # parallel.cluster=slurm: each SLURM job runs `cores` single-threaded workers, over TLS
    queue: null       # the partition; null = the cluster's default
    account: null     # the account charged; null = yours
    cores: 8          # cores per job, as many worker processes
    memory: 16GB      # memory per job
    walltime: "04:00:00"   # a job's time limit
    lifetime: 3h45m   # a worker retires after this, its tasks moving to others, before the walltime would end
                      # it mid-task (dask-jobqueue's advice: --lifetime below the walltime)
    lifetime_stagger: 10m   # lifetimes spread by up to this, so the workers do not all retire at once
    minimum_jobs: 0   # adaptive bounds: jobs kept while the run has work (0: none when idle)
    maximum_jobs: 16  # at most this many jobs at once
    shared_temp_directory: null   # without parallel.security's files, the run makes TLS credentials of its own
                      # (Security.temporary()) and writes the workers' copy here, a folder their nodes read
                      # (readable by you only, removed when the run ends); null = the folder the run starts in

model:
  hidden: 68          # hidden units (cells of a study may set their own)
  lr: 0.005           # Adam learning rate (cells of a study may set their own)
  hidden_activation: sigmoid   # sigmoid (docs/model.md#the-network) | tanh
  loop_feed: output   # Jordan loop input at step t: the network's own gesture output at t-1 (output),
                      # or the gesture target at t-1 (target: teacher forcing)
  loop_start: pad     # Jordan loop input at t = 0: the padding's trigger-off gesture (pad: zero under stay, the
                      # base under base) | zero (the zero gesture under both paddings; the same as pad under stay)
  loop_gradient: through   # back-propagation through the loop fed by the network's own output (through: the
                      # closed loop) | stopped (the looped output an input of the next step, its gradient not
                      # followed back); teacher forcing (loop_feed=target) has no gradient through the loop either way
  recurrent_init: glorot_uniform   # the context (hidden -> hidden) weights' initialiser: glorot_uniform (the
                      # paper's "Glorot uniform initializer", like every other weight matrix) | orthogonal
                      # (Keras' recurrent layers' default, drawn after the Glorot draws: the other weights stay)
  tau: 1.0            # hidden units' time constant (>= 1): h_t = (1 - 1/tau) h_{t-1} + (1/tau) f(...), leaky
                      # integrators in continuous time (the paper's future work); 1 = discrete-time units.
                      # A study's cell may set its own (study.cells.<name>.tau). Every engine has them.

train:
  sub_epochs: 20000   # Adam steps; one fresh 22-sequence sub-epoch each
  steps: 12           # time steps per sequence
  max_objects: 10     # sequences for n = 0..max_objects objects
  locations: 20       # visual locations (must match the gesture table)
  adam_betas: [0.9, 0.999]   # Adam's beta1 and beta2, each in [0, 1): the decay rates of its moment estimates
  adam_eps: 1.0e-8    # Adam's epsilon (> 0): TensorFlow 1's AdamOptimizer default (Keras': 1.0e-7)
  adam_eps_form: algorithm_1   # where adam_eps is added: to the root of the bias-corrected second moment
                      # (algorithm_1: Kingma and Ba's Algorithm 1, torch's Adam) | to the uncorrected root
                      # (epsilon_hat: their formula before section 2.1, TensorFlow's and Keras' Adam of the time)
  loss: sum           # how the numbers' and the gestures' squared errors make the loss trained on: sum (over
                      # units, steps and sequences, both blocks unweighted: the paper's "sum squared error") |
                      # mean (each block's mean over its units, steps and sequences, the two added: Keras'
                      # compile(loss='mse') with two outputs). Losses recorded are the sums either way.
  dtype: float32      # float32 | float64
  engine: compiled    # compiled: the hand-written population pass, its recurrent core and Adam compiled
                      # from C++ on first use (fastest; float32; needs g++ or $CXX) | backprop: the same
                      # pass in torch (any dtype) | autograd: model.network.forward + torch.autograd (the check)
  chunk: 500          # sub-epochs of data drawn per vectorised draw (does not change the numbers)
  max_population: 15  # repetitions trained together as one batched population per joblib task
  substeps: 1         # network steps per step of a sequence: inputs held, targets on every substep, each step
                      # scored at its last substep; above 1 (with both outputs) results.csv gets `synchrony`,
                      # the lag in substeps from the gesture reaching its target to the word (any engine)

numbers:
  encoding: one_hot   # one_hot: one output unit per number word (the paper's) | phonetic: each word a vector of
                      # phonological features (numbers.words), sigmoid units trained on those targets and read
                      # as the nearest word (scoring.word_threshold); the paper's future work
  words: english      # phonetic: the word table, a name in conf/words/ (english) or the path of a YAML file of
                      # your own (conf/words/english.yaml documents the format and its sources)

scoring:
  word_threshold: 0.5 # a number unit must exceed this to count as a spoken word; phonetic words: the nearest
                      # word is said if the output's projection on its vector, o.w/|w|^2, exceeds this (at 0.5:
                      # the output is nearer to the word than to silence, the zero vector; for one-hot words
                      # the same rule as above)
  gesture_window: n_plus_1   # the steps a sequence's gesture score counts: n_plus_1 (the first n+1, the paper's rule) |
                             # pointing (those of the first n+1 whose target is a location: the home step
                             # is not scored under base) | n (the first n) | all (every step)
  word_rule: most_active     # how a step's word is read: most_active (the most active number unit, if it exceeds
                             # word_threshold) | every_unit (each unit on its own side of word_threshold: the word's
                             # unit above, every other below; one-hot words only)
  gesture_tolerance: null    # how a gesture output is judged right: null (its nearest prototype is the target's) | a
                             # number t in (0, 1] (it lies within t times the distance from the target's prototype
                             # to the nearest other one; 0.5: nearer than half-way)
  gesture_prototypes: all    # the prototypes a gesture output is read among: all (the 20 locations, the base and the
                             # zero gesture) | targets (those due at some scored step: the locations, and the base
                             # under base padding)
  empty_set: false           # also score the trigger-on sequences with no object (n = 0: silence, one gesture step)
  trigger_off: false         # also score the trigger-off sequences (silence; the padding's gesture in the window)

gestures:
  table: null         # CSV of gesture prototypes; null = the shipped robot table countgrid/robot/postures.csv
  scale: 1.0          # the table's PCA scores multiplied by this factor (inputs, targets, loop start and the
                      # scoring prototypes alike); a sensitivity, not a reading
  robot:              # with table null: the robot's choices the paper leaves open (docs/robot.md#7-what-the-paper-does-not-pin-down,
                      # conf/robot_variants.yaml); another combination reads its shipped table, countgrid/robot/tables/,
                      # or one generated on its first use (seconds; kept in ~/.cache/countgrid/robot-tables or
                      # $COUNTGRID_ROBOT_CACHE)
    base: home        # the arm's base posture: home (the simulator's) | zero (hanging, every joint 0) | elbow_limit
                      # (hanging, the elbow at its 15.5-degree limit)
    line_height: root # "15 cm above its hip": root (the waist, the root frame) | hip_joints (the legs' joints, 12 cm lower)
    line_centre: midline   # the line's centre: midline (the body's) | shoulder (in front of the right shoulder)
    record: simulated # the joints stored: simulated (read back after the simulated motion) | solver (the solver's solution)
    line_front: root  # "30 cm in front of it", from: root (the root frame's origin, inside the waist) | waist (the
                      # waist's front, 3.2 cm ahead) | chest (the chest's front at the line's height, 6.0 cm ahead)
    line_spacing: ends     # the 20 locations "uniformly distributed" over the 30 cm: ends (the first and last at the
                           # line's ends) | cells (each at the centre of one of 20 equal cells)
    pointing_order: from_base   # from_base (every pointing solved from the base posture) | left_to_right (one
                                # after the other, each from the previous pointing's posture)
    pca_scaling: centred   # the PCA's angles: centred (mean-centred, unscaled) | standardised (per joint)
    pca_fit: postures      # the PCA fitted on: postures (the 21, the base among them) | targets (the 20 pointings)

# The learning rate of a Study 2 cell, by what it was pre-trained with: a name from the study's
# `stage2.rates` (conf/study/2.yaml: stage2 = the Stage 2 rate, 0.001; no_pretraining = the "No" cells'
# rate, model.lr). Unused by studies without pre-training.
pretrained_lr:
  recite: stage2      # cells pre-trained with Stage 1A only
  point: stage2       # cells pre-trained with Stage 1B only
  both: stage2        # cells pre-trained with both stages

hydra:
  # (the folder of the searches' results, sweeps/, is on the search path through countgrid's Hydra plugin,
  # hydra_plugins/countgrid_searchpath: a user's hydra.searchpath=[...] adds to it)
  job:
    name: countgrid
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  help:
    app_name: countgrid
    header: |
      countgrid: Pecyna & Cangelosi's model of learning to count with gestures, as a grid of cells.
      python -m countgrid [+study=1|2] [group=option ...] [key=value ...]    (-m: a sweep over comma-separated values)
    footer: |
      For example: python -m countgrid +study=2 gesture_pad=base reading=inferred store=DIR/ n_jobs=8;
      python -m countgrid -m hydra/launcher=slurm +study=1 seed=0,1,2 (docs/clusters.md). Each key's whole text:
      docs/reference/config.md. Other commands: python -m countgrid.report RUN_DIR..., python -m countgrid.tune,
      python -m countgrid.robot, python -m countgrid.inspect RUN_DIR, python -m countgrid.bench
    # the groups and keys come from the schema and the comments in conf/ (countgrid/command/helptext.py)
    template: |
      ${hydra.help.header}
      == Config groups (group=option; a study: +study=NAME) ==
      ${countgrid_help:groups}

      == Keys (key=value as this command line composes it, (type) and meaning) ==
      ${countgrid_help:keys}

      ${hydra.help.footer}
