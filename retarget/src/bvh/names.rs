//! Joint-name maps from common BVH naming schemes to the SMPL joints.
//!
//! Names are compared after [`normalize`]: any `prefix:` (e.g. `mixamorig:`) or a bare
//! leading `mixamorig` is dropped, then case, `_`, `-`, `.` and spaces are ignored, so
//! `mixamorig:LeftUpLeg`, `Left_Up_Leg` and `leftupleg` are the same name. Several
//! schemes spell different joints the same way (`Spine1` is SMPL's first spine joint but
//! Mixamo's second; `lFoot` is the SMPL-X toe joint but CMU's ankle), so a file is matched
//! against each scheme whole and the scheme that recognises the most SMPL joints wins.
//!
//! Each SMPL joint lists candidate names in order of preference; the first one present in
//! the file is used and a file joint is never used twice.

use crate::skeleton::{Joint, NUM_JOINTS};

/// A family of joint names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NamingScheme {
    /// SMPL's own names (`pelvis`, `left_hip`, … as written by `write_bvh`) and the
    /// SMPL-X style (`Pelvis`, `L_Hip`, `Spine1`, …).
    Smpl,
    /// Mixamo / Unity style: `Hips`, `Spine`, `Spine1`, `Spine2`, `LeftUpLeg`,
    /// `LeftArm`, … (also `LeftUpperArm`, `Chest`, `UpperChest`).
    Mixamo,
    /// The CMU mocap BVH conversion (cgspeed): `Hips`, `LowerBack`, `Spine`, `Spine1`,
    /// `LHipJoint`, `LeftUpLeg`, …, `LeftFingerBase`.
    CmuConversion,
    /// The CMU/Daz/Poser style: `hip`, `abdomen`, `chest`, `neck`, `head`, `lCollar`,
    /// `lShldr`, `lForeArm`, `lHand`, `lThigh`/`lButtock`, `lShin`, `lFoot`.
    CmuDaz,
    /// Reallusion Character Creator / iClone (`CC_Base_Hip`, `CC_Base_Pelvis`,
    /// `CC_Base_Waist`, `CC_Base_Spine01`, `CC_Base_L_Thigh`, `CC_Base_L_Calf`,
    /// `CC_Base_L_Upperarm`, …), as in iClone's exports of the CMU database.
    ReallusionCc,
}

impl NamingScheme {
    /// All schemes, in tie-break order.
    pub const ALL: [NamingScheme; 5] = [
        NamingScheme::Smpl,
        NamingScheme::Mixamo,
        NamingScheme::CmuConversion,
        NamingScheme::CmuDaz,
        NamingScheme::ReallusionCc,
    ];

    /// A short name for reports.
    pub fn label(self) -> &'static str {
        match self {
            NamingScheme::Smpl => "smpl",
            NamingScheme::Mixamo => "mixamo",
            NamingScheme::CmuConversion => "cmu-conversion",
            NamingScheme::CmuDaz => "cmu-daz",
            NamingScheme::ReallusionCc => "reallusion-cc",
        }
    }

    /// Candidate normalised names for `joint`, most preferred first.
    fn candidates(self, joint: Joint) -> &'static [&'static str] {
        use Joint::*;
        match self {
            NamingScheme::Smpl => match joint {
                Pelvis => &["pelvis", "root", "hips", "hip"],
                LeftHip => &["lefthip", "lhip"],
                RightHip => &["righthip", "rhip"],
                Spine1 => &["spine1"],
                LeftKnee => &["leftknee", "lknee"],
                RightKnee => &["rightknee", "rknee"],
                Spine2 => &["spine2"],
                LeftAnkle => &["leftankle", "lankle"],
                RightAnkle => &["rightankle", "rankle"],
                Spine3 => &["spine3"],
                LeftFoot => &["leftfoot", "lfoot"],
                RightFoot => &["rightfoot", "rfoot"],
                Neck => &["neck"],
                LeftCollar => &["leftcollar", "lcollar"],
                RightCollar => &["rightcollar", "rcollar"],
                Head => &["head"],
                LeftShoulder => &["leftshoulder", "lshoulder"],
                RightShoulder => &["rightshoulder", "rshoulder"],
                LeftElbow => &["leftelbow", "lelbow"],
                RightElbow => &["rightelbow", "relbow"],
                LeftWrist => &["leftwrist", "lwrist"],
                RightWrist => &["rightwrist", "rwrist"],
                LeftHand => &["lefthand", "lhand"],
                RightHand => &["righthand", "rhand"],
            },
            NamingScheme::Mixamo => match joint {
                Pelvis => &["hips", "pelvis", "hip"],
                LeftHip => &["leftupleg", "leftupperleg", "leftthigh"],
                RightHip => &["rightupleg", "rightupperleg", "rightthigh"],
                Spine1 => &["spine"],
                LeftKnee => &["leftleg", "leftlowerleg", "leftshin"],
                RightKnee => &["rightleg", "rightlowerleg", "rightshin"],
                Spine2 => &["spine1", "chest"],
                LeftAnkle => &["leftfoot"],
                RightAnkle => &["rightfoot"],
                Spine3 => &["spine2", "upperchest"],
                LeftFoot => &["lefttoebase", "lefttoe", "lefttoes"],
                RightFoot => &["righttoebase", "righttoe", "righttoes"],
                Neck => &["neck"],
                LeftCollar => &["leftshoulder"],
                RightCollar => &["rightshoulder"],
                Head => &["head"],
                LeftShoulder => &["leftarm", "leftupperarm"],
                RightShoulder => &["rightarm", "rightupperarm"],
                LeftElbow => &["leftforearm", "leftlowerarm"],
                RightElbow => &["rightforearm", "rightlowerarm"],
                LeftWrist => &["lefthand"],
                RightWrist => &["righthand"],
                LeftHand => &["lefthandmiddle1", "lefthandindex1"],
                RightHand => &["righthandmiddle1", "righthandindex1"],
            },
            NamingScheme::CmuConversion => match joint {
                Pelvis => &["hips"],
                LeftHip => &["leftupleg"],
                RightHip => &["rightupleg"],
                Spine1 => &["lowerback"],
                LeftKnee => &["leftleg"],
                RightKnee => &["rightleg"],
                Spine2 => &["spine"],
                LeftAnkle => &["leftfoot"],
                RightAnkle => &["rightfoot"],
                Spine3 => &["spine1"],
                LeftFoot => &["lefttoebase", "lefttoe"],
                RightFoot => &["righttoebase", "righttoe"],
                Neck => &["neck"],
                LeftCollar => &["leftshoulder"],
                RightCollar => &["rightshoulder"],
                Head => &["head"],
                LeftShoulder => &["leftarm"],
                RightShoulder => &["rightarm"],
                LeftElbow => &["leftforearm"],
                RightElbow => &["rightforearm"],
                LeftWrist => &["lefthand"],
                RightWrist => &["righthand"],
                LeftHand => &["leftfingerbase", "lefthandindex1"],
                RightHand => &["rightfingerbase", "righthandindex1"],
            },
            NamingScheme::CmuDaz => match joint {
                Pelvis => &["hip", "hips", "pelvis"],
                LeftHip => &["lthigh", "lbuttock"],
                RightHip => &["rthigh", "rbuttock"],
                Spine1 => &["abdomen", "abdomenlower"],
                LeftKnee => &["lshin"],
                RightKnee => &["rshin"],
                Spine2 => &["abdomen2", "abdomenupper"],
                LeftAnkle => &["lfoot"],
                RightAnkle => &["rfoot"],
                Spine3 => &["chest", "chestlower"],
                LeftFoot => &["ltoe", "ltoes", "lmetatarsals"],
                RightFoot => &["rtoe", "rtoes", "rmetatarsals"],
                Neck => &["neck", "necklower"],
                LeftCollar => &["lcollar"],
                RightCollar => &["rcollar"],
                Head => &["head"],
                LeftShoulder => &["lshldr", "lshldrbend", "lshoulder"],
                RightShoulder => &["rshldr", "rshldrbend", "rshoulder"],
                LeftElbow => &["lforearm", "lforearmbend"],
                RightElbow => &["rforearm", "rforearmbend"],
                LeftWrist => &["lhand"],
                RightWrist => &["rhand"],
                LeftHand => &["lmid1", "lindex1"],
                RightHand => &["rmid1", "rindex1"],
            },
            NamingScheme::ReallusionCc => match joint {
                Pelvis => &["ccbasepelvis", "ccbasehip"],
                LeftHip => &["ccbaselthigh"],
                RightHip => &["ccbaserthigh"],
                Spine1 => &["ccbasewaist"],
                LeftKnee => &["ccbaselcalf"],
                RightKnee => &["ccbasercalf"],
                Spine2 => &["ccbasespine01"],
                LeftAnkle => &["ccbaselfoot"],
                RightAnkle => &["ccbaserfoot"],
                Spine3 => &["ccbasespine02"],
                LeftFoot => &["ccbaseltoebase"],
                RightFoot => &["ccbasertoebase"],
                Neck => &["ccbasenecktwist01"],
                LeftCollar => &["ccbaselclavicle"],
                RightCollar => &["ccbaserclavicle"],
                Head => &["ccbasehead"],
                LeftShoulder => &["ccbaselupperarm"],
                RightShoulder => &["ccbaserupperarm"],
                LeftElbow => &["ccbaselforearm"],
                RightElbow => &["ccbaserforearm"],
                LeftWrist => &["ccbaselhand"],
                RightWrist => &["ccbaserhand"],
                LeftHand => &["ccbaselmid1", "ccbaselindex1"],
                RightHand => &["ccbasermid1", "ccbaserindex1"],
            },
        }
    }
}

/// Normalises a joint name for matching: drops any `prefix:` and a bare leading
/// `mixamorig`, lowercases, and removes `_`, `-`, `.` and whitespace.
pub fn normalize(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    let mut out: String = base
        .chars()
        .filter(|c| !matches!(c, '_' | '-' | '.' | '|') && !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect();
    if let Some(rest) = out.strip_prefix("mixamorig") {
        if !rest.is_empty() {
            out = rest.to_string();
        }
    }
    out
}

/// Which file joint (index into the file's joint list) plays each SMPL joint.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JointMap {
    /// The scheme that matched best.
    pub scheme: NamingScheme,
    /// `source[smpl_index]` = index of the file joint, if any.
    pub source: [Option<usize>; NUM_JOINTS],
}

impl JointMap {
    /// Number of SMPL joints that found a file joint.
    pub fn num_mapped(&self) -> usize {
        self.source.iter().filter(|s| s.is_some()).count()
    }
}

/// Maps file joint names onto SMPL joints with one scheme.
fn map_with(scheme: NamingScheme, normalized: &[String]) -> JointMap {
    let mut source = [None; NUM_JOINTS];
    let mut used = vec![false; normalized.len()];
    for joint in Joint::ALL {
        'cands: for cand in scheme.candidates(joint) {
            for (i, n) in normalized.iter().enumerate() {
                if !used[i] && n == cand {
                    used[i] = true;
                    source[joint.index()] = Some(i);
                    break 'cands;
                }
            }
        }
    }
    JointMap { scheme, source }
}

/// Picks the naming scheme that recognises the most SMPL joints (ties go to the earlier
/// scheme in [`NamingScheme::ALL`]) and returns its map.
pub fn map_joint_names<S: AsRef<str>>(names: &[S]) -> JointMap {
    let normalized: Vec<String> = names.iter().map(|n| normalize(n.as_ref())).collect();
    let mut best = map_with(NamingScheme::Smpl, &normalized);
    for scheme in &NamingScheme::ALL[1..] {
        let m = map_with(*scheme, &normalized);
        if m.num_mapped() > best.num_mapped() {
            best = m;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_strips_prefix_case_and_separators() {
        assert_eq!(normalize("mixamorig:LeftUpLeg"), "leftupleg");
        assert_eq!(normalize("Character1:Left_Up Leg"), "leftupleg");
        assert_eq!(normalize("mixamorigLeftArm"), "leftarm");
        assert_eq!(normalize("L_Hip"), "lhip");
    }

    #[test]
    fn schemes_resolve_spine1_by_context() {
        let mixamo = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"];
        let m = map_joint_names(&mixamo);
        assert_eq!(m.scheme, NamingScheme::Mixamo);
        assert_eq!(m.source[Joint::Spine1.index()], Some(1));
        assert_eq!(m.source[Joint::Spine3.index()], Some(3));

        let cmu = [
            "Hips",
            "LowerBack",
            "Spine",
            "Spine1",
            "Neck",
            "Neck1",
            "Head",
        ];
        let m = map_joint_names(&cmu);
        assert_eq!(m.scheme, NamingScheme::CmuConversion);
        assert_eq!(m.source[Joint::Spine1.index()], Some(1));
        assert_eq!(m.source[Joint::Spine3.index()], Some(3));

        let smpl: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
        let m = map_joint_names(&smpl);
        assert_eq!(m.scheme, NamingScheme::Smpl);
        assert_eq!(m.num_mapped(), NUM_JOINTS);
        for j in Joint::ALL {
            assert_eq!(m.source[j.index()], Some(j.index()));
        }
    }

    #[test]
    fn cmu_daz_names_map_feet_to_ankles() {
        let names = [
            "hip", "abdomen", "chest", "neck", "head", "lCollar", "lShldr", "lForeArm", "lHand",
            "rCollar", "rShldr", "rForeArm", "rHand", "lButtock", "lThigh", "lShin", "lFoot",
            "rButtock", "rThigh", "rShin", "rFoot",
        ];
        let m = map_joint_names(&names);
        assert_eq!(m.scheme, NamingScheme::CmuDaz);
        assert_eq!(m.source[Joint::LeftAnkle.index()], Some(16));
        assert_eq!(
            m.source[Joint::LeftHip.index()],
            Some(14),
            "thigh beats buttock"
        );
        assert_eq!(m.source[Joint::Spine3.index()], Some(2));
        assert_eq!(m.source[Joint::Spine2.index()], None);
    }
}
