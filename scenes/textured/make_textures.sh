#!/bin/sh
# Writes this scene's two small texture images with oiiotool (committed; rerun to remake them):
# tiles.png, a colour checker with soft noise; bump.png, a grey-scale ridge pattern.
set -e
cd "$(dirname "$0")"
oiiotool --pattern checker:width=16:height=16:color1=0.75,0.55,0.35:color2=0.25,0.35,0.55 128x128 3 \
  --pattern noise:type=gaussian:mean=0:stddev=0.04:seed=1 128x128 3 --add --clamp:min=0:max=1 \
  -d uint8 -o tiles.png
oiiotool --pattern checker:width=8:height=8:color1=1:color2=0 128x128 1 --blur 5x5 -d uint8 -o bump.png
