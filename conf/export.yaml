# `python -m addressee.export`: a trained model as three graphs for a robot's runtime (method §13, docs/export.md).
#   python -m addressee.export run=RUN out=DIR [format=onnx|torchscript] [quantize=int8]
run: ???  # a run folder (config.yaml + weights.pt), runs:/<run_id> or models:/<name>/<version>
out: ???  # output folder: frame_encoder, temporal, sequence (.onnx or .pt), export.json, config.yaml
format: onnx  # onnx (ONNX Runtime is the reference runtime) | torchscript
quantize: null  # int8: ONNX Runtime's dynamic quantisation of the linear layers (format=onnx)

hydra:
  run:
    dir: ${outputs_dir:}/export/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
