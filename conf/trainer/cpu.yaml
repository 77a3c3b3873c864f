# lightning.Trainer arguments
accelerator: cpu
devices: 1
precision: 32-true
max_epochs: 50  # method §7
deterministic: true  # same seed + config → same metrics on the CPU
num_sanity_val_steps: 0
log_every_n_steps: 10
enable_progress_bar: true
enable_model_summary: false
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
channels_last: false  # not a Trainer argument: the face CNN's memory format (training/build.py)
bf16_where_native: false  # not a Trainer argument: true turns a bf16 precision into 32-true on a CPU without bf16 matmul (training/build.py)
keep_freed_memory: true  # not a Trainer argument: freed large blocks reused, not page-faulted anew (training/memory.py)
fill_uninitialized_memory: false  # not a Trainer argument: with deterministic, torch's fill of every new tensor (a debugging aid; training/build.py)
