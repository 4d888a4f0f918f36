# Snakemake on a SLURM cluster: `snakemake --workflow-profile profiles/slurm all` (add
# `--config profile=paper` for the paper's protocol), from a login node, inside tmux or screen:
# Snakemake stays running and submits one SLURM job per rule (or group, below). Needs the
# SLURM executor plugin pinned in requirements.txt, and this checkout on a file system every
# node sees. Each rule's threads, mem_mb and runtime (minutes) come from the rules
# (workflow/rules/common.smk says where the figures come from); `paperrepro cost
# profile=paper` gives the training's size.
executor: slurm
jobs: 100          # SLURM jobs queued or running at once; your site's limit may be lower
latency-wait: 60   # s: a shared file system may show a node's outputs late
retries: 1         # a failed job is resubmitted once (training with twice the time and memory)
printshellcmds: true
# A group job (below) runs its jobs one after another (the plugin's jobstep executor runs them
# with --jobs 1), so it asks for one core and the sum of their runtimes. Every rule runs on
# one core.
cores: 1

# Job states from squeue, not sacct: sacct needs the accounting database (slurmdbd), which many
# small clusters lack, and without it the plugin never sees a job finish. squeue forgets a job
# MinJobAge seconds after it ends (`scontrol show config | grep MinJobAge`): keep that at least
# 300, or set `slurm-status-command: sacct` where accounting runs.
slurm-status-command: squeue
# s before the first status check (the plugin's default is 40): short jobs finish sooner.
slurm-init-seconds-before-status-checks: 2
# Without slurm_account (below) the plugin guesses one with sacct; with no accounting database
# it prints "sacct: invalid option" and submits without -A, which is harmless.
# slurm-qos: "normal"   # a QoS for every job, where your site uses them

default-resources:
  # Edit for your site. Unset, SLURM uses the cluster's default partition.
  # slurm_partition: "compute"
  # slurm_account: "my_project"
  # slurm_extra: "'--mail-type=FAIL'"   # other sbatch options (not ones the plugin sets)
  # Rules that set none use these (every rule sets both).
  mem_mb: 1000
  runtime: 30                 # minutes

# Per-rule changes, e.g. another partition for the training jobs. The paper profile's are 60
# rules of 16 folds each, train_joint_0_15 to train_joint_944_959 (`snakemake --list-rules`);
# the longest ask for 42 min (2500 epochs of 16 folds), and each saves its state every
# train.checkpoint_minutes, so a preempted or timed-out job resumes where it was (retries).
# set-resources:
#   train_joint_0_15:
#     slurm_partition: "long"

# Small jobs share a SLURM job: a SLURM job costs about 10 s to start (inside a group, about 5 s
# a job). The runs need no group: each job already walks datagen.runs_per_job of them (10: 40
# jobs of about 3 min for the paper). Training and walks stay one SLURM job each: up to 42 min
# each for the paper, checkpointed inside. Gathering a joint's chunks is a local rule: it runs
# here, in seconds, not as a SLURM job.
groups:
  - resolved_config=setup
  - robot=setup
  - clean_dataset=dataset
  - fig3=dataset
  - folds=dataset
  - fig6=report
  - tables=report
  - fig7_fig8=report
  - fig9=report
  - gif=report
  - report=report
group-components:
  - setup=2
  - dataset=2
