<?xml version="1.0" encoding="utf-8"?>
<!-- The twin of cornell.toml in Mitsuba 3 XML (tests/rendering/mitsuba_xml.rs: identical images). -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>   <!-- Mitsuba counts segments: ours + 1 -->
        <integer name="rr_depth" value="3"/>
    </integrator>
    <sensor type="thinlens">
        <float name="fov" value="39.3"/>
        <string name="fov_axis" value="y"/>
        <float name="aperture_radius" value="4"/>
        <float name="focus_distance" value="900"/>
        <float name="near_clip" value="0.5"/>
        <transform name="to_world">
            <lookat origin="278, 273, -800" target="278, 273, -799" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
            <integer name="seed" value="7"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="40"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.06, 0.08"/>
    </emitter>

    <bsdf type="twosided" id="white">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.75, 0.75, 0.75"/>
        </bsdf>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <rgb name="reflectance" value="0.6 0.05 0.05"/>
    </bsdf>
    <bsdf type="roughconductor" id="brass">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.25"/>
        <rgb name="specular_reflectance" value="0.9, 0.6, 0.25"/>
    </bsdf>
    <bsdf type="conductor" id="chrome">
        <spectrum name="specular_reflectance" value="0.8"/>
    </bsdf>
    <bsdf type="dielectric" id="glass">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1"/>
    </bsdf>

    <!-- Rectangles: [-1, 1]^2 at z = 0; columns (edge1 / 2, edge2 / 2, normal, centre). -->
    <shape type="rectangle">     <!-- floor -->
        <transform name="to_world">
            <matrix value="0 280 0 280  0 0 1 0  280 0 0 280  0 0 0 1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">     <!-- back wall -->
        <transform name="to_world">
            <matrix value="0 280 0 280  280 0 0 280  0 0 -1 560  0 0 0 1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">     <!-- red wall -->
        <transform name="to_world">
            <matrix value="0 0 -1 560  0 280 0 280  280 0 0 280  0 0 0 1"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle">     <!-- light -->
        <transform name="to_world">
            <matrix value="65 0 0 278  0 0 -1 548  0 53 0 280  0 0 0 1"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="17, 12, 4"/>
        </emitter>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0"/>
        </bsdf>
    </shape>
    <shape type="obj">
        <string name="filename" value="../../scenes/cornell-box/blocks.obj"/>
        <ref id="brass"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="150" y="100" z="150"/>
        <float name="radius" value="60"/>
        <ref id="glass"/>
    </shape>
    <shape type="sphere">
        <transform name="to_world">
            <scale value="50"/>
            <translate x="420" y="80" z="120"/>
        </transform>
        <ref id="chrome"/>
    </shape>
</scene>
