<?xml version="1.0" encoding="utf-8"?>
<!-- Plastics: a smooth one (blue), a rough GGX one (alpha 0.2, red) and a rough Beckmann one
     (alpha 0.1, grey), under a point light and a dim constant sky. plastics-mitsuba.exr is
     Mitsuba 3's rendering of this file (profiling/mitsuba_reference.py), which
     tests/rendering/materials.rs renders against. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
        <integer name="rr_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="y"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 6" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="grey">
        <rgb name="reflectance" value="0.7, 0.7, 0.7"/>
    </bsdf>
    <bsdf type="plastic" id="smooth">
        <rgb name="diffuse_reflectance" value="0.2, 0.4, 0.7"/>
    </bsdf>
    <bsdf type="roughplastic" id="rough_ggx">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.2"/>
        <rgb name="diffuse_reflectance" value="0.7, 0.3, 0.2"/>
    </bsdf>
    <bsdf type="roughplastic" id="rough_beckmann">
        <float name="alpha" value="0.1"/>
        <rgb name="diffuse_reflectance" value="0.5, 0.5, 0.5"/>
    </bsdf>

    <shape type="rectangle">     <!-- floor, y = 0, facing +y -->
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="4"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="rectangle">     <!-- back wall, z = -2, facing +z -->
        <transform name="to_world">
            <scale x="4" y="2" z="1"/>
            <translate x="0" y="2" z="-2"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.3" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <ref id="smooth"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.1" y="0.55" z="0.2"/>
        <float name="radius" value="0.55"/>
        <ref id="rough_ggx"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.4" y="0.5" z="0.1"/>
        <float name="radius" value="0.5"/>
        <ref id="rough_beckmann"/>
    </shape>

    <emitter type="point">
        <point name="position" x="-1.5" y="2.5" z="1.5"/>
        <rgb name="intensity" value="6, 5, 4"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.15, 0.18"/>
    </emitter>
</scene>
