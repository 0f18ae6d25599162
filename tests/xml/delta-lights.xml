<?xml version="1.0" encoding="utf-8"?>
<!-- Point, spot and directional lights over a floor and a back wall with a glossy and a diffuse
     sphere; no area light, no environment. delta-lights-mitsuba.exr is Mitsuba 3's rendering of
     this file (profiling/mitsuba_reference.py), which tests/rendering/lights.rs renders against. -->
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
    <bsdf type="diffuse" id="green">
        <rgb name="reflectance" value="0.2, 0.6, 0.25"/>
    </bsdf>
    <bsdf type="roughconductor" id="gold">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.2"/>
        <rgb name="specular_reflectance" value="0.9, 0.7, 0.3"/>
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
        <point name="center" x="-1" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <ref id="gold"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.1" y="0.5" z="0.3"/>
        <float name="radius" value="0.5"/>
        <ref id="green"/>
    </shape>

    <emitter type="point">
        <point name="position" x="-1.5" y="2.5" z="1.5"/>
        <rgb name="intensity" value="6, 5, 4"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="2, 3, 1" target="1.2, 0, -0.5" up="0, 1, 0"/>
        </transform>
        <rgb name="intensity" value="4, 8, 12"/>
        <float name="cutoff_angle" value="25"/>
        <float name="beam_width" value="15"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" x="0.3" y="-1" z="-0.6"/>
        <rgb name="irradiance" value="0.8, 0.6, 0.5"/>
    </emitter>
</scene>
