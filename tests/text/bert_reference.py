#!/usr/bin/env python3
"""Independent PyTorch reference for the C++ BERT encoder (tests/text).

Reads and writes safetensors with its own few lines (no safetensors or
transformers package needed; Debian's python3-torch is enough) and runs BERT
as Hugging Face's BertModel defines it: embeddings + LayerNorm, post-LN
encoder layers, additive attention mask of float32's minimum on padding keys.

    bert_reference.py tiny OUT_DIR [--dtype F32|F16|BF16] [--names plain|bert|gamma]
                      [--act gelu|gelu_new] [--eps EPS] [--unaligned] [--seed N]
        writes config.json, vocab.txt, model.safetensors of a small random BERT,
        plus reference.json with id sequences and their last-layer states
        (each alone, and all together as one padded, masked batch).

    bert_reference.py run MODEL_DIR IDS_JSON OUT_JSON
        IDS_JSON: {"sequences": [[id, ...], ...]}; writes {"states": [...]} with
        each sequence's last-layer states (L x H), run one at a time.
"""
import argparse
import json
import math
import os
import struct
import sys

import torch
import torch.nn.functional as F

DTYPES = {"F32": torch.float32, "F16": torch.float16, "BF16": torch.bfloat16, "I64": torch.int64}


def read_safetensors(path):
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    buf = data[8 + n:]
    tensors = {}
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        begin, end = entry["data_offsets"]
        dtype = DTYPES[entry["dtype"]]
        t = torch.frombuffer(bytearray(buf[begin:end]), dtype=dtype) if end > begin else torch.empty(0, dtype=dtype)
        tensors[name] = t.reshape(entry["shape"])
    return tensors


def write_safetensors(path, tensors, unaligned=False):
    header, chunks, offset = {}, [], 0
    for name, t in tensors.items():
        raw = t.contiguous().view(torch.uint8).numpy().tobytes() if t.numel() else b""
        name_dtype = {v: k for k, v in DTYPES.items()}[t.dtype]
        header[name] = {"dtype": name_dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(raw)]}
        chunks.append(raw)
        offset += len(raw)
    header["__metadata__"] = {"format": "pt"}
    text = json.dumps(header, separators=(",", ":")).encode()
    if unaligned:
        # Data then starts at an odd address: the reader must copy, not map.
        if (8 + len(text)) % 4 == 0:
            text += b" "
    else:
        text += b" " * ((8 - (8 + len(text)) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for c in chunks:
            f.write(c)


class Weights:
    """Looks tensors up with or without 'bert.' and with gamma/beta names."""

    def __init__(self, tensors):
        self.tensors = tensors

    def __call__(self, name):
        for prefix in ("", "bert."):
            for cand in (name, name.replace("LayerNorm.weight", "LayerNorm.gamma").replace("LayerNorm.bias", "LayerNorm.beta")):
                if prefix + cand in self.tensors:
                    return self.tensors[prefix + cand].to(torch.float32)
        raise KeyError(name)


def activation(name):
    if name == "gelu":
        return lambda x: F.gelu(x)
    if name in ("gelu_new", "gelu_pytorch_tanh"):
        return lambda x: F.gelu(x, approximate="tanh")
    if name == "relu":
        return F.relu
    raise ValueError(name)


@torch.no_grad()
def forward(cfg, w, ids, mask):
    """ids, mask: B x L int64. Returns B x L x H float32."""
    h, heads = cfg["hidden_size"], cfg["num_attention_heads"]
    d = h // heads
    eps = cfg.get("layer_norm_eps", 1e-12)
    act = activation(cfg.get("hidden_act", "gelu"))
    b, length = ids.shape
    x = (w("embeddings.word_embeddings.weight")[ids]
         + w("embeddings.position_embeddings.weight")[torch.arange(length)][None]
         + w("embeddings.token_type_embeddings.weight")[0][None, None])
    x = F.layer_norm(x, (h,), w("embeddings.LayerNorm.weight"), w("embeddings.LayerNorm.bias"), eps)
    additive = (1.0 - mask[:, None, None, :].to(torch.float32)) * torch.finfo(torch.float32).min
    for i in range(cfg["num_hidden_layers"]):
        p = f"encoder.layer.{i}."

        def lin(x, name):
            return F.linear(x, w(p + name + ".weight"), w(p + name + ".bias"))

        def split(t):
            return t.view(b, length, heads, d).transpose(1, 2)

        q = split(lin(x, "attention.self.query"))
        k = split(lin(x, "attention.self.key"))
        v = split(lin(x, "attention.self.value"))
        scores = q @ k.transpose(-1, -2) / math.sqrt(d) + additive
        context = (scores.softmax(-1) @ v).transpose(1, 2).reshape(b, length, h)
        a = F.layer_norm(lin(context, "attention.output.dense") + x, (h,),
                         w(p + "attention.output.LayerNorm.weight"), w(p + "attention.output.LayerNorm.bias"), eps)
        inner = act(lin(a, "intermediate.dense"))
        x = F.layer_norm(lin(inner, "output.dense") + a, (h,),
                         w(p + "output.LayerNorm.weight"), w(p + "output.LayerNorm.bias"), eps)
    return x


def make_tiny(args):
    os.makedirs(args.out_dir, exist_ok=True)
    g = torch.Generator().manual_seed(args.seed)
    words = ["the", "red", "chair", "table", "lamp", "on", "left", "of", "a", "small", "##s", "##ing",
             "wooden", "near", "window", ",", ".", "blue", "cup", "book"]
    vocab = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"] + words
    # Rows past the vocabulary, padded to a multiple of 8 as real models pad: the random ids below reach them.
    cfg = {"architectures": ["BertModel"], "model_type": "bert", "vocab_size": (len(vocab) + 3 + 7) // 8 * 8,
           "hidden_size": 32, "num_hidden_layers": 2, "num_attention_heads": 4, "intermediate_size": 48,
           "max_position_embeddings": 16, "type_vocab_size": 2, "layer_norm_eps": args.eps,
           "hidden_act": args.act, "pad_token_id": 0, "position_embedding_type": "absolute"}
    h, inter = cfg["hidden_size"], cfg["intermediate_size"]

    def rnd(*shape, scale=1.0, offset=0.0):
        return torch.randn(*shape, generator=g) * scale + offset

    t = {"embeddings.word_embeddings.weight": rnd(cfg["vocab_size"], h),
         "embeddings.position_embeddings.weight": rnd(cfg["max_position_embeddings"], h, scale=0.5),
         "embeddings.token_type_embeddings.weight": rnd(2, h, scale=0.5),
         "embeddings.LayerNorm.weight": rnd(h, scale=0.2, offset=1.0),
         "embeddings.LayerNorm.bias": rnd(h, scale=0.2)}
    # Weights large enough that attention is far from uniform and GELU bends.
    s_h, s_i = 1.5 / math.sqrt(h), 1.5 / math.sqrt(inter)
    for i in range(cfg["num_hidden_layers"]):
        p = f"encoder.layer.{i}."
        for name in ("query", "key", "value"):
            t[p + f"attention.self.{name}.weight"] = rnd(h, h, scale=s_h)
            t[p + f"attention.self.{name}.bias"] = rnd(h, scale=0.1)
        t[p + "attention.output.dense.weight"] = rnd(h, h, scale=s_h)
        t[p + "attention.output.dense.bias"] = rnd(h, scale=0.1)
        t[p + "attention.output.LayerNorm.weight"] = rnd(h, scale=0.2, offset=1.0)
        t[p + "attention.output.LayerNorm.bias"] = rnd(h, scale=0.2)
        t[p + "intermediate.dense.weight"] = rnd(inter, h, scale=s_h)
        t[p + "intermediate.dense.bias"] = rnd(inter, scale=0.5)
        t[p + "output.dense.weight"] = rnd(h, inter, scale=s_i)
        t[p + "output.dense.bias"] = rnd(h, scale=0.1)
        t[p + "output.LayerNorm.weight"] = rnd(h, scale=0.2, offset=1.0)
        t[p + "output.LayerNorm.bias"] = rnd(h, scale=0.2)
    # Pooler: present in real checkpoints, unused by the encoder.
    t["pooler.dense.weight"] = rnd(h, h, scale=s_h)
    t["pooler.dense.bias"] = rnd(h, scale=0.1)

    dtype = DTYPES[args.dtype]
    stored = {}
    for name, v in t.items():
        if args.names in ("bert", "gamma"):
            name = "bert." + name
        if args.names == "gamma":
            name = name.replace("LayerNorm.weight", "LayerNorm.gamma").replace("LayerNorm.bias", "LayerNorm.beta")
        stored[name] = v.to(dtype)
    # HF checkpoints carry position_ids as I64; the reader must tolerate it.
    stored["embeddings.position_ids"] = torch.arange(cfg["max_position_embeddings"], dtype=torch.int64)[None]
    write_safetensors(os.path.join(args.out_dir, "model.safetensors"), stored, unaligned=args.unaligned)
    with open(os.path.join(args.out_dir, "config.json"), "w") as f:
        json.dump(cfg, f, indent=2)
    with open(os.path.join(args.out_dir, "vocab.txt"), "w") as f:
        f.write("\n".join(vocab) + "\n")

    w = Weights(stored)  # the reference uses exactly the stored (rounded) values
    lengths = [2, 5, 9, cfg["max_position_embeddings"]]
    sequences = []
    for n in lengths:
        inner = torch.randint(5, cfg["vocab_size"], (n - 2,), generator=g).tolist()
        sequences.append([2] + inner + [3])
    single = [forward(cfg, w, torch.tensor([s]), torch.ones(1, len(s), dtype=torch.int64))[0].tolist()
              for s in sequences]
    length = max(lengths)
    ids = torch.zeros(len(sequences), length, dtype=torch.int64)
    mask = torch.zeros_like(ids)
    for b, s in enumerate(sequences):
        ids[b, :len(s)] = torch.tensor(s)
        mask[b, :len(s)] = 1
    batch = forward(cfg, w, ids, mask)
    ref = {"sequences": sequences, "single": single,
           "batch": {"length": length, "ids": ids.flatten().tolist(), "mask": mask.flatten().tolist(),
                     "states": batch.reshape(-1, h).tolist()}}
    with open(os.path.join(args.out_dir, "reference.json"), "w") as f:
        json.dump(ref, f)


def run(args):
    with open(os.path.join(args.model_dir, "config.json")) as f:
        cfg = json.load(f)
    w = Weights(read_safetensors(os.path.join(args.model_dir, "model.safetensors")))
    with open(args.ids_json) as f:
        sequences = json.load(f)["sequences"]
    states = [forward(cfg, w, torch.tensor([s]), torch.ones(1, len(s), dtype=torch.int64))[0].tolist()
              for s in sequences]
    with open(args.out_json, "w") as f:
        json.dump({"states": states}, f)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    tiny = sub.add_parser("tiny")
    tiny.add_argument("out_dir")
    tiny.add_argument("--dtype", default="F32", choices=["F32", "F16", "BF16"])
    tiny.add_argument("--names", default="plain", choices=["plain", "bert", "gamma"])
    tiny.add_argument("--act", default="gelu")
    tiny.add_argument("--eps", type=float, default=1e-12)
    tiny.add_argument("--unaligned", action="store_true")
    tiny.add_argument("--seed", type=int, default=0)
    r = sub.add_parser("run")
    r.add_argument("model_dir")
    r.add_argument("ids_json")
    r.add_argument("out_json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    make_tiny(args) if args.command == "tiny" else run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
