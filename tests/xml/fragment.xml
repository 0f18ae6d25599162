<scene version="3.0.0">
    <!-- Included by every-element.xml: declarations used through refs (one before, one after
         the including file defines what it refers to). -->
    <bsdf type="diffuse" id="textured">
        <texture type="bitmap" name="reflectance">
            <string name="filename" value="checker.png"/>
        </texture>
    </bsdf>
    <emitter type="area" id="lamp">
        <rgb name="radiance" value="$lamp"/>
    </emitter>
</scene>
