<?xml version="1.0"?>
<!-- Every element of the supported subset (scenes/README.md, "Mitsuba 3 XML"), for
     tests/rendering/mitsuba_xml.rs. Not a pretty scene. -->
<scene version="3.0.0">
    <default name="res" value="32"/>
    <default name="lamp" value="8, 8, 6"/>
    <include filename="fragment.xml"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>           <!-- fov_axis x (the default) -->
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="100"/>
        <transform name="to_world">
            <rotate y="1" angle="180"/>
            <translate x="0" y="1" z="6"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="2"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="24"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.hdr"/>
        <float name="scale" value="0.5"/>
        <transform name="to_world">
            <rotate y="1" angle="90"/>
        </transform>
    </emitter>

    <bsdf type="conductor" id="gold">
        <string name="material" value="Au"/>
    </bsdf>
    <bsdf type="roughconductor" id="copper">
        <float name="alpha" value="0.2"/>        <!-- Beckmann, the default -->
        <rgb name="eta" value="0.200438, 0.924033, 1.10221"/>
        <rgb name="k" value="3.91295, 2.45285, 2.14219"/>
    </bsdf>
    <bsdf type="plastic" id="plastic">
        <rgb name="diffuse_reflectance" value="0.2, 0.4, 0.7"/>
    </bsdf>
    <bsdf type="roughplastic" id="roughplastic">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.3"/>
        <float name="int_ior" value="1.5"/>
    </bsdf>
    <bsdf type="dielectric" id="glass">
        <string name="int_ior" value="bk7"/>
        <string name="ext_ior" value="air"/>
    </bsdf>

    <shape type="rectangle">          <!-- a window pane -->
        <transform name="to_world">
            <scale x="0.5" y="0.8"/>
            <translate x="1.5" y="0.8" z="1.5"/>
        </transform>
        <bsdf type="thindielectric"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="twosided">
            <ref id="textured"/>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.4"/>
            <translate x="-1.2" y="0.4"/>
        </transform>
        <ref id="gold"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <ref id="glass"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.3" y="0.3" z="0.4"/>
        <float name="radius" value="0.3"/>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.09"/>
            <float name="int_ior" value="1.33"/>
            <float name="ext_ior" value="1"/>
        </bsdf>
    </shape>
    <shape type="disk">
        <transform name="to_world">
            <scale value="0.6"/>
            <rotate x="1" angle="90"/>
            <translate y="2.5"/>
        </transform>
        <ref id="lamp"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="../../scenes/cornell-box/blocks.obj"/>
        <boolean name="face_normals" value="true"/>
        <boolean name="flip_normals" value="true"/>
        <transform name="to_world">
            <scale value="0.002"/>
            <translate x="0.6" y="0" z="-0.5"/>
        </transform>
        <ref id="copper"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="quad-ascii.ply"/>
        <transform name="to_world">
            <scale value="0.3"/>
            <translate x="1.2" y="1.2" z="-1"/>
        </transform>
        <ref id="plastic"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="tetra-binary.ply"/>
        <transform name="to_world">
            <scale value="0.5"/>
            <translate x="-0.5" y="0" z="1"/>
        </transform>
        <ref id="roughplastic"/>
    </shape>
</scene>
