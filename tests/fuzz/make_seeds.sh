#!/bin/sh
# Regenerates the DEM seeds of fuzz_dem in tests/fuzz/corpus/dem/: tiny
# rasters of each kind the reader handles (north-up and south-up GeoTIFF,
# integer and float, nodata, NaN, a mask, geographic degrees, no
# georeferencing, a rotated geotransform, ESRI ASCII, a VRT).  Needs
# gdal-bin.  The files are committed; run this only to change them.
set -e
D=$(dirname "$0")/corpus/dem
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
mkdir -p "$D"
printf 'ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 10\nNODATA_value -9999\n1 2 3 4\n5 -9999 7 8\n9 10 11 nan\n' > "$D/grid.asc"
cp "$D/grid.asc" "$T/grid.asc"
gdal_translate -q -of GTiff -ot Float32 "$T/grid.asc" "$D/f32_nodata.tif"
gdal_translate -q -of GTiff -ot Int16 -a_srs EPSG:32632 "$T/grid.asc" "$D/i16_utm.tif"
gdal_translate -q -of GTiff -ot Float64 -a_srs EPSG:4326 -a_ullr 6 45.1 6.2 45 "$T/grid.asc" "$D/f64_degrees.tif"
gdal_translate -q -of GTiff -ot Byte -co COMPRESS=DEFLATE "$T/grid.asc" "$D/byte_deflate.tif" 2>/dev/null
gdal_translate -q -of GTiff -ot Float32 -co TILED=YES -co BLOCKXSIZE=16 -co BLOCKYSIZE=16 "$T/grid.asc" "$D/tiled.tif"
gdal_create -q -of GTiff -outsize 3 2 -bands 1 -ot Float32 -burn 5 -a_ullr 0 0 30 20 "$D/south_up.tif"
gdal_create -q -of GTiff -outsize 2 2 -bands 1 -ot Float32 -burn 1 "$D/no_georef.tif"
gdal_create -q -of GTiff -outsize 1 1 -bands 1 -ot Float32 -burn 3 -a_srs EPSG:3857 -a_ullr 0 10 10 0 "$D/one_cell.tif"
gdal_translate -q -of GTiff -ot Float32 -b 1 -mask 1 --config GDAL_TIFF_INTERNAL_MASK YES \
    "$T/grid.asc" "$D/masked.tif"
cat > "$D/rotated.vrt" <<'VRT'
<VRTDataset rasterXSize="3" rasterYSize="2">
  <GeoTransform>0, 10, 2, 30, 1, -10</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"/>
</VRTDataset>
VRT
cat > "$D/claims_huge.vrt" <<'VRT'
<VRTDataset rasterXSize="1000000" rasterYSize="1000000">
  <GeoTransform>0, 1, 0, 1000000, 0, -1</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"><NoDataValue>-9999</NoDataValue></VRTRasterBand>
</VRTDataset>
VRT
cat > "$D/small.vrt" <<'VRT'
<VRTDataset rasterXSize="3" rasterYSize="2">
  <SRS>EPSG:32632</SRS>
  <GeoTransform>500000, 10, 0, 5000020, 0, -10</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"><NoDataValue>0</NoDataValue></VRTRasterBand>
</VRTDataset>
VRT
ls -l "$D"
