# Applied automatically to `snakemake` runs of this workflow (override with
# --workflow-profile none). A run killed mid-way is started again with the same command:
# incomplete outputs are redone, finished ones kept; one bad sample never stops the rest.
rerun-incomplete: true
keep-going: true
printshellcmds: true
