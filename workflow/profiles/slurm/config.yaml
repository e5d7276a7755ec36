# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm).
# Use, from the login node, in a folder every compute node sees (shared filesystem):
#   pip install -e ".[slurm]"
#   snakemake --workflow-profile workflow/profiles/slurm --config data_dir=/shared/THEIR_FOLDER
# Tested on a one-node SLURM 22.05 (tests/cluster/); see README "Running on a cluster".
executor: slurm
# At most this many cluster jobs queued or running at once.
jobs: 100
# Seconds to wait for an output to appear on the login node's view of the shared
# filesystem after its job ended (NFS/Lustre attribute caches lag).
latency-wait: 60
# A failed job is submitted once more (node failure, a transient filesystem error).
retries: 1
# The default profile's behaviour, which --workflow-profile replaces: one bad sample
# never stops the rest, and a job cut off mid-way (preemption, time limit, a killed
# snakemake) is redone on the next run.
keep-going: true
rerun-incomplete: true
printshellcmds: true

default-resources:
  # SITE SETTINGS. Unset, sbatch uses the cluster's default partition (the one `sinfo`
  # marks with *) and no account. Set them where your site requires it:
  # slurm_partition: "standard"
  # slurm_account: "mylab"
  # Time limit (minutes) and memory (MB) of every job not listed below.
  runtime: 20
  mem_mb: 2000
set-resources:
  demo_sample:
    runtime: 10
    mem_mb: 1500
  segment:
    # Decoding 1080p 240 fps movies: two decoder threads, frames streamed.
    runtime: 30
    mem_mb: 3000
  dynamics:
    # Pressure, clocks, growth fit (seconds) and the mechanics: the 2D axisymmetric FE
    # level, when chosen, takes up to a minute per sample.
    runtime: 30
    mem_mb: 4000
  verification:
    runtime: 15
    mem_mb: 4000
# CPUs per job (sbatch --cpus-per-task) are the rule's threads; no cpus_per_task
# resource, which a group job would add up across its rules instead of layering.
set-threads:
  segment: 2
# The CPUs of one group job: its rules are layered to fit (rules that fit run side by
# side, the rest one after another). Not a limit on the whole cluster.
cores: 2

# Fewer, larger cluster jobs: the short per-sample rules of one sample run as ONE
# SLURM job (a group job; its time limit is the sum of its rules' runtimes, its memory
# and CPUs the largest set of its rules run side by side). A sample's dynamics
# (pressure, clocks, growth fit and the FE mechanics: heavier, own limits) and the
# summary job that reads it (scalars and rheometry) are a second job.
# Across-sample rules stay separate jobs. Only this profile groups: local runs and
# per-rule re-runs (`--force results/frames/X.csv`) are unchanged.
groups:
  demo_sample: sample
  segment: sample
  qc_movie: sample
  dynamics: mechanics
  summary: mechanics
# Samples per group job. With hundreds of short movies, raise them (say 4) to bundle
# several samples' chains into one job, at the cost of a longer time limit.
group-components:
  sample: 1
  mechanics: 1
