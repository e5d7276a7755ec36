# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm).
# Use: pip install -e ".[slurm]"; snakemake --workflow-profile workflow/profiles/slurm
# Adjust slurm_partition / slurm_account to your site.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
keep-going: true
default-resources:
  slurm_partition: "standard"
  runtime: 20
  mem_mb: 2000
  cpus_per_task: 1
set-resources:
  demo_sample:
    runtime: 10
    mem_mb: 1500
  segment:
    # Decoding 1080p 240 fps movies: two decoder threads, frames streamed.
    runtime: 30
    mem_mb: 3000
    cpus_per_task: 2
  mechanics:
    # The 2D axisymmetric FE level, when chosen, takes up to a minute per sample.
    runtime: 30
    mem_mb: 4000
  verification:
    runtime: 15
    mem_mb: 4000
set-threads:
  segment: 2
