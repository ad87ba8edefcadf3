#!/usr/bin/env python3
"""Stable Diffusion 2 inpainting for `flowanything inpaint` (the paper's generative fill).

Refines the filled pixels of generated img2 frames with the diffusers
StableDiffusionInpaintPipeline ("stabilityai/stable-diffusion-2-inpainting" or a local copy of it).
It needs a GPU, PyTorch, diffusers and the model weights; none of that is available on the build
machines, so this script is documented and syntax-checked here but not run (docs/realism.md).

Per sample:   flowanything inpaint DATASET \
                --inpaint-command 'python3 tools/inpaint/sd2_inpaint.py --model DIR {image} {mask} {out}'
In batches:   flowanything inpaint DATASET --batch 16 \
                --inpaint-command 'python3 tools/inpaint/sd2_inpaint.py --model DIR --list {list}'
(the model then loads once per batch; {list} is a file of IMAGE<TAB>MASK<TAB>OUT lines).

{image} has the fill pixels zeroed, {mask} is 255 where to fill. The pipeline works at a multiple of
8 px (512 px is its training size): the image is resized to --size on its longer side, inpainted,
and resized back; flowanything keeps only the mask pixels of {out}, so the rest of img2 stays
exactly as rendered. Seeds are fixed per sample (--seed plus a hash of the file name), so a rerun
after a kill gives the same pixels.
"""
import argparse
import hashlib
import sys


def load_pipeline(model, device, dtype_name):
    import torch
    from diffusers import StableDiffusionInpaintPipeline

    dtype = torch.float16 if dtype_name == "fp16" else torch.float32
    pipe = StableDiffusionInpaintPipeline.from_pretrained(model, torch_dtype=dtype)
    pipe = pipe.to(device)
    pipe.set_progress_bar_config(disable=True)
    return pipe


def inpaint_one(pipe, image_path, mask_path, out_path, args):
    import torch
    from PIL import Image, ImageFilter

    image = Image.open(image_path).convert("RGB")
    mask = Image.open(mask_path).convert("L")
    w, h = image.size
    scale = args.size / max(w, h)
    sw, sh = max(8, int(round(w * scale / 8)) * 8), max(8, int(round(h * scale / 8)) * 8)
    # A slightly grown mask lets the model blend into the rendered border.
    grown = mask.filter(ImageFilter.MaxFilter(2 * args.grow + 1)) if args.grow > 0 else mask
    seed = args.seed + int(hashlib.sha1(image_path.encode()).hexdigest()[:8], 16)
    generator = torch.Generator(device=args.device).manual_seed(seed)
    result = pipe(
        prompt=args.prompt,
        negative_prompt=args.negative_prompt,
        image=image.resize((sw, sh), Image.BICUBIC),
        mask_image=grown.resize((sw, sh), Image.NEAREST),
        width=sw,
        height=sh,
        num_inference_steps=args.steps,
        guidance_scale=args.guidance,
        generator=generator,
    ).images[0]
    result.resize((w, h), Image.BICUBIC).save(out_path)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="stabilityai/stable-diffusion-2-inpainting",
                   help="diffusers model folder or hub id (weights must be available locally)")
    p.add_argument("--device", default="cuda")
    p.add_argument("--dtype", default="fp16", choices=["fp16", "fp32"])
    p.add_argument("--size", type=int, default=512, help="longer side the pipeline runs at (multiple of 8)")
    p.add_argument("--steps", type=int, default=25)
    p.add_argument("--guidance", type=float, default=7.5)
    p.add_argument("--prompt", default="a photo, natural background, high quality")
    p.add_argument("--negative-prompt", default="text, watermark, person, object, blurry")
    p.add_argument("--grow", type=int, default=2, help="px the mask is grown by for the model")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--list", help="batch file of IMAGE<TAB>MASK<TAB>OUT lines")
    p.add_argument("files", nargs="*", help="IMAGE MASK OUT (one sample)")
    args = p.parse_args(argv)
    if args.list:
        with open(args.list) as f:
            jobs = [line.rstrip("\n").split("\t") for line in f if line.strip()]
    elif len(args.files) == 3:
        jobs = [args.files]
    else:
        p.error("give IMAGE MASK OUT or --list FILE")
    pipe = load_pipeline(args.model, args.device, args.dtype)
    for image, mask, out in jobs:
        inpaint_one(pipe, image, mask, out, args)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
